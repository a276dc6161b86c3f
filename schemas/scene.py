"""Scene files: a user's own Hydra scene for ``radarflow simulate hydra-scene --set scene=FILE``.

Radar labs plan a measurement as "these objects, this beam sweep, the human on
these spots"; a scene file says that in the manifest's own truth format (SPEC
section 2), so a scene that was simulated reads the same as one that was
measured.  Everything is in the global frame of SPEC section 1 (m; the TI
cascade stands at the origin facing +y), and azimuths are the radar's local
ones (deg, positive to the radar's left, i.e. towards -x)::

    experiment: corner-trashcan        # catalog name (default: hydra-scene)
    description: around a drywall corner via a metal trashcan
    beams_deg: [0]                     # TX beam sweep (default [0]); or "-30:30:10"
    background: true                   # also an empty-scene capture, trial "bg" (default false)
    objects:                           # in every trial (the room)
      - {id: trashcan, kind: trashcan, x: 0.0, y: 3.0, role: reflector}
      - {id: wall, kind: wall, points: [[0.6, 0.1], [0.6, 1.8]], material: drywall, role: clutter}
    trials:                            # trial name -> what that trial adds
      t000: [{id: human, kind: human, x: 1.8, y: 1.4}]
      t001: [{id: human, kind: human, range_m: 2.5, azimuth_deg: 100}]

Objects take the truth fields (``id, kind, x, y, radius, points, material,
role``) plus ``height`` (m), ``thickness_m`` and ``closed`` (extended
objects), and ``range_m`` + ``azimuth_deg`` instead of ``x`` + ``y``.
``beyond_fov`` is not given: the simulator computes it from the beams.  Kinds
and materials are checked against the simulator's tables where the scene is
built (:func:`radarflow.ops.scenarios_hydra.hydra_scene_experiment`).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from radarflow.schemas.manifest import EXPERIMENT_RE, ID_RE, TRIAL_RE, validation_messages

EXTENDED_KINDS = ("plane", "polyline", "wall")
MAX_SCENE_TRIALS = 2000


def number_list(text: str) -> list[float]:
    """``"a,b,c"`` or ``"start:stop:step"`` (stop included) as floats; ``ValueError`` when malformed or empty.

    Examples
    --------
    >>> number_list("-30:30:15"), number_list("1, 2.5")
    ([-30.0, -15.0, 0.0, 15.0, 30.0], [1.0, 2.5])
    """
    text = text.strip()
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
            if not s > 0:
                raise ValueError
            vals = np.round(np.arange(a, b + s / 2, s), 6).tolist()
        else:
            vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError("expected numbers 'a,b,c' or 'start:stop:step'") from None
    if not vals:
        raise ValueError("gives no values")
    return [float(v) for v in vals]


class SceneObject(BaseModel):
    """One object of a scene file (the manifest truth format plus simulator fields)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    id: str = Field(pattern=ID_RE.pattern)
    kind: str
    x: float | None = None
    y: float | None = None
    range_m: float | None = Field(default=None, ge=0)
    azimuth_deg: float | None = Field(default=None, ge=-360, le=360)
    radius: float | None = Field(default=None, gt=0, le=10)
    height: float | None = Field(default=None, gt=0, le=20)
    points: list[tuple[float, float]] | None = None
    closed: bool = False
    thickness_m: float = Field(default=0.0, ge=0, le=2)
    material: str | None = None
    role: Literal["target", "reflector", "clutter"] = "target"

    @model_validator(mode="after")
    def _where(self) -> SceneObject:
        polar = self.range_m is not None or self.azimuth_deg is not None
        cart = self.x is not None or self.y is not None
        if self.kind in EXTENDED_KINDS:
            if not self.points or len(self.points) < 2:
                raise ValueError(f"an extended {self.kind!r} needs points: at least 2 [x, y] vertices")
            if polar or cart or self.radius is not None:
                raise ValueError(f"an extended {self.kind!r} is placed by its points, not x/y/range_m/azimuth_deg/radius")
            return self
        if self.points is not None or self.closed or self.thickness_m:
            raise ValueError(f"points/closed/thickness_m are for extended kinds ({', '.join(EXTENDED_KINDS)}), "
                             f"not {self.kind!r}")
        if polar and cart:
            raise ValueError("give either x and y or range_m and azimuth_deg, not both")
        if polar and (self.range_m is None or self.azimuth_deg is None):
            raise ValueError("range_m and azimuth_deg go together")
        if cart and (self.x is None or self.y is None):
            raise ValueError("x and y go together")
        if not (polar or cart):
            raise ValueError(f"a point-like {self.kind!r} needs x and y (or range_m and azimuth_deg)")
        return self

    def xy(self) -> tuple[float, float]:
        """Global (x, y) of a point-like object; polar positions are the reference radar's (origin, facing +y)."""
        if self.x is not None:
            return float(self.x), float(self.y)
        a = math.radians(self.azimuth_deg)
        return -self.range_m * math.sin(a), self.range_m * math.cos(a)


class SceneSpec(BaseModel):
    """A scene file: the room, the beams and one entry per trial."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    experiment: str = Field(default="hydra-scene", pattern=EXPERIMENT_RE.pattern)
    description: str = ""
    beams_deg: list[float] = Field(default_factory=lambda: [0.0], min_length=1, max_length=64)
    background: bool = False
    objects: list[SceneObject] = Field(default_factory=list)
    trials: dict[str, list[SceneObject]] = Field(min_length=1, max_length=MAX_SCENE_TRIALS)
    _source: str = PrivateAttr(default="scene")

    @property
    def source(self) -> str:
        """Where the scene came from (the file path :func:`parse_scene` was given), for error messages."""
        return self._source

    @field_validator("beams_deg", mode="before")
    @classmethod
    def _beams(cls, v: Any) -> Any:
        if isinstance(v, (int, float)):
            return [v]
        if isinstance(v, str):
            return number_list(v)  # its ValueError reads "beams_deg: <why> (got '<text>')"
        return v

    @field_validator("beams_deg")
    @classmethod
    def _beam_range(cls, v: list[float]) -> list[float]:
        bad = [b for b in v if abs(b) > 90]
        if bad:
            raise ValueError(f"beam {bad[0]!r} deg lies outside the TX array's [-90, 90] deg")
        return v

    @model_validator(mode="after")
    def _names(self) -> SceneSpec:
        env = {o.id for o in self.objects}
        if len(env) != len(self.objects):
            raise ValueError("objects: two objects share an id")
        for trial, objs in self.trials.items():
            if not TRIAL_RE.fullmatch(trial) or trial == "bg":
                raise ValueError(f"trials: {trial!r} is not a valid trial name (lower-case letters, digits, _ and -; "
                                 f"'bg' is the background capture's)")
            ids = [o.id for o in objs]
            clash = sorted((set(ids) & env) | {i for i in ids if ids.count(i) > 1})
            if clash:
                raise ValueError(f"trials.{trial}: object id {clash[0]!r} is used twice in that trial's scene")
        if not any(o.role == "target" for objs in self.trials.values() for o in objs) and not any(
                o.role == "target" for o in self.objects):
            raise ValueError("the scene has no object with role target (nothing would be scored)")
        return self


def parse_scene(text: str, source: str = "scene") -> SceneSpec:
    """Validate a scene file's YAML text; raise one ``ValueError`` line naming ``source`` and the field.

    Examples
    --------
    >>> s = parse_scene("trials: {t000: [{id: h, kind: human, range_m: 2, azimuth_deg: 90}]}")
    >>> [round(v, 3) for v in s.trials["t000"][0].xy()]
    [-2.0, 0.0]
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"{source}: not valid YAML: {getattr(e, 'problem', e)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a mapping with 'trials' (and 'objects', 'beams_deg', ...), "
                         f"got {type(data).__name__}")
    try:
        spec = SceneSpec.model_validate(data)
    except ValidationError as e:
        raise ValueError(f"{source}: " + "; ".join(validation_messages(e)).replace("Value error, ", "")) from None
    spec._source = source
    return spec


__all__ = ["EXTENDED_KINDS", "SceneObject", "SceneSpec", "number_list", "parse_scene"]
