"""Algorithm runs: catalog -> ops -> products + Parquet rows, as Prefect tasks.

One *unit* of work is what one algorithm call consumes: a capture cell for
Hydra (radar, pose, orientation, trial), a trial for MPL and MULDAR (every
radar/pose/orientation fused).  A unit yields one run per variant, each with
its SPEC section 4 run key; a run's ``metrics`` file is written last, so its
presence means the run is complete (what ``resume`` checks).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import xarray as xr
import yaml

from radarflow.catalog import results as rs
from radarflow.catalog.store import Store, cell_key
from radarflow.catalog.version import code_version
from radarflow.ops import scoring
from radarflow.ops.detections import AlgorithmResult
from radarflow.ops.metrics import outline_points, targets
from radarflow.schemas.results import run_key as make_run_key


@dataclass(frozen=True)
class Unit:
    experiment: str
    trial: str
    radar: str | None = None
    pose: int | None = None
    orientation_deg: float | None = None
    cells: tuple[str, ...] = ()
    background: tuple[str, ...] = ()

    @classmethod
    def from_dict(cls, d: dict) -> Unit:
        """The inverse of ``asdict`` after a JSON round trip (lists back to tuples)."""
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


@dataclass
class AlgorithmSpec:
    name: str
    params_cls: Callable[[], type]
    variants: tuple[str, ...]
    primary: str
    kind: str
    per_cell: bool
    compute: Callable[[xr.Dataset, Unit, Any, xr.Dataset | None], AlgorithmResult]
    score: Callable[[AlgorithmResult, list[dict], list[str]], list[dict]]
    extra: dict = field(default_factory=dict)


def _hydra_params():
    from radarflow.ops.hydra import HydraParams

    return HydraParams


def _mpl_params():
    from radarflow.ops.mpl import MplParams

    return MplParams


def _muldar_params():
    from radarflow.ops.muldar import MuldarParams

    return MuldarParams


def _hydra_compute(ds, unit, params, background):
    from radarflow.ops.hydra import hydra_localize

    cell = ds.sel(radar=unit.radar, pose=unit.pose, orientation=unit.orientation_deg, trial=unit.trial)
    return hydra_localize(cell, params, background=background)


def _hydra_background(ds, unit) -> xr.Dataset | None:
    if not unit.background:
        return None
    trial = unit.background[0].rsplit("__", 1)[1]
    return ds.sel(radar=unit.radar, pose=unit.pose, orientation=unit.orientation_deg, trial=trial)


def _mpl_compute(ds, unit, params, background):
    from radarflow.ops.mpl import mpl_localize

    return mpl_localize(ds.sel(trial=unit.trial), params, background=background)


def _muldar_compute(ds, unit, params, background):
    from radarflow.ops.muldar import muldar_image

    scene = ds.sel(trial=unit.trial).isel(pose=0, orientation=0)
    return muldar_image(scene, params)


ALGORITHMS: dict[str, AlgorithmSpec] = {
    "hydra": AlgorithmSpec(
        "hydra", _hydra_params, ("single-bounce", "double-bounce", "triple-bounce", "baseline"), "triple-bounce",
        "fmcw", True, _hydra_compute, scoring.score_hydra,
    ),
    "mpl": AlgorithmSpec(
        "mpl", _mpl_params, ("mpl", "sigma-superposition", "mpl-beam"), "mpl", "uwb", False, _mpl_compute,
        lambda r, t, v: scoring.score_point_sets(r, t, v, squared=False, per_target=True),
    ),
    "muldar": AlgorithmSpec(
        "muldar", _muldar_params, ("muldar", "mono", "multi"), "muldar", "fmcw", False, _muldar_compute,
        lambda r, t, v: scoring.score_point_sets(r, t, v, squared=True),
    ),
}


def algorithm(name: str) -> AlgorithmSpec:
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}") from None


def parse_params(pairs: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """``["cap=6", "method=exact", "beams=[0, 10]", "grid_y_m=0,2.6"]`` -> dict.

    Values are parsed as YAML scalars/lists; a bare comma-separated list of numbers (``0,2.6``) is
    a list too, as a shell user would write it.
    """
    out: dict[str, Any] = {}
    for p in pairs:
        if "=" not in p:
            raise ValueError(f"--param {p!r}: expected key=value")
        k, v = p.split("=", 1)
        try:
            val = yaml.safe_load(v) if v.strip() else ""
        except yaml.YAMLError:
            val = v
        if isinstance(val, str) and "," in val:
            try:
                parts = [yaml.safe_load(x) for x in val.split(",")]
            except yaml.YAMLError:
                parts = []
            if parts and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in parts):
                val = parts
        out[k.strip()] = val
    return out


def resolve_params(alg: str, params: dict[str, Any]):
    """Validate user parameters into the op's pydantic model (all defaults filled in)."""
    import pydantic

    cls = algorithm(alg).params_cls()
    try:
        return cls(**params)
    except pydantic.ValidationError as e:
        first = e.errors()[0]
        if not first["loc"]:  # a check across parameters (the model's validator): its message names them
            raise ValueError(f"--param: {first['msg'].removeprefix('Value error, ')}") from None
        loc = ".".join(str(x) for x in first["loc"])
        valid = ", ".join(sorted(cls.model_fields))
        extra = f"; valid parameters: {valid}" if first["type"] == "extra_forbidden" else ""
        raise ValueError(f"--param {loc}: {first['msg']} (got {first.get('input')!r}){extra}") from None


def param_table(alg: str) -> list[dict[str, Any]]:
    """Every ``--param`` of ``alg``: name, default (JSON-ready) and description, from its pydantic model."""
    cls = algorithm(alg).params_cls()
    defaults = cls().model_dump(mode="json")
    return [{"name": name, "default": defaults.get(name), "description": f.description or ""}
            for name, f in sorted(cls.model_fields.items())]


def plan_units(store: Store, alg: str, experiment: str, trials: list[str] | None = None) -> list[Unit]:
    """The units of work of ``alg`` on ``experiment`` (background trials excluded)."""
    spec = algorithm(alg)
    ds = store.open(experiment)
    if ds.attrs.get("kind") != spec.kind:
        raise ValueError(f"{alg} needs a {spec.kind} experiment; {experiment!r} is {ds.attrs.get('kind')!r}")
    bg = json.loads(ds.attrs.get("background_cells", "[]"))
    bg_trials = {b["trial"] for b in bg}
    cap = np.asarray(ds["captured"].values)
    radars, poses = ds.radar.values.tolist(), ds.pose.values.tolist()
    orients, all_trials = ds.orientation.values.tolist(), ds.trial.values.tolist()
    if trials:
        unknown = [t for t in trials if t not in all_trials]
        if unknown:
            raise ValueError(f"experiment {experiment!r} has no trial {unknown[0]!r}; trials: {', '.join(all_trials)}")
    units = []
    for ti, trial in enumerate(all_trials):
        if trial in bg_trials or (trials and trial not in trials):
            continue
        idx = list(zip(*np.nonzero(cap[:, :, :, ti])))
        if not idx:
            continue
        keys = [cell_key(radars[r], poses[p], orients[o], trial) for r, p, o in idx]
        if spec.per_cell:
            for (r, p, o), key in zip(idx, keys):
                bkeys = tuple(
                    cell_key(b["radar"], b["pose"], b["orientation_deg"], b["trial"])
                    for b in bg
                    if (b["radar"], b["pose"], float(b["orientation_deg"])) == (radars[r], poses[p], float(orients[o]))
                )
                units.append(Unit(experiment, trial, radars[r], int(poses[p]), float(orients[o]), (key,), bkeys[:1]))
        else:
            bkeys = tuple(cell_key(b["radar"], b["pose"], b["orientation_deg"], b["trial"]) for b in bg)
            units.append(Unit(experiment, trial, cells=tuple(keys), background=bkeys))
    if not units:
        raise ValueError(f"experiment {experiment!r} has no captured non-background cell to run {alg} on")
    return units


def expected_variants(alg: str, params_resolved: dict) -> list[str]:
    """The variants one run of ``alg`` with these parameters produces (its run keys)."""
    spec = algorithm(alg)
    if alg == "mpl" and not params_resolved.get("beam_weighted"):
        return [v for v in spec.variants if v != "mpl-beam"]
    return list(spec.variants)


def unit_run_keys(store: Store, alg: str, unit: Unit, params_resolved: dict, data_version: str | None = None) -> dict[str, str]:
    dv = data_version or store.data_version(unit.experiment, list(unit.cells + unit.background))
    return {
        v: make_run_key(
            experiment=unit.experiment, trial=unit.trial, radar=unit.radar, pose=unit.pose,
            orientation_deg=unit.orientation_deg, data_version=dv, algorithm=alg, variant=v,
            params=params_resolved, code_version=code_version(),
        )
        for v in expected_variants(alg, params_resolved)
    }


def runs_written(store: Store, alg: str, keys: dict[str, str], sweep_id: str) -> bool:
    """Whether every run key's metrics are in the sweep's partition (what ``resume`` skips)."""
    return all(rs.has_part(store.loc, "metrics", sweep_id=sweep_id, algorithm=alg, run_key=k) for k in keys.values())


def run_unit(store_url: str, alg: str, unit: Unit, params: dict, sweep_id: str = "adhoc", *, resume: bool = False) -> dict:
    """Compute one unit and write its products, detections and metrics. Returns a summary dict."""
    spec = algorithm(alg)
    store = Store(store_url)
    p = resolve_params(alg, params)
    resolved = p.model_dump(mode="json")
    dv = store.data_version(unit.experiment, list(unit.cells + unit.background))
    keys = unit_run_keys(store, alg, unit, resolved, dv)
    if resume and runs_written(store, alg, keys, sweep_id):
        return {"unit": asdict(unit), "run_keys": keys, "skipped": True}
    # Hydra reads one small cell (+ background) per unit: plain lazy zarr arrays avoid a dask
    # scheduler call per variable; MPL and MULDAR read many cells and keep the dask-backed view.
    ds = store.open(unit.experiment, dask=alg != "hydra")
    background = _hydra_background(ds, unit) if alg == "hydra" else None
    if alg == "mpl" and unit.background:
        bg_trial = unit.background[0].rsplit("__", 1)[1]
        background = ds.sel(trial=bg_trial)
    t0 = time.perf_counter()
    result = spec.compute(ds, unit, p, background)
    seconds = time.perf_counter() - t0
    truth = _truth_for(ds, unit.trial)
    produced = [v for v in expected_variants(alg, resolved) if v in _produced(spec, result)]
    metric_rows = spec.score(result, truth, produced)
    code = code_version()
    common = {
        "experiment": unit.experiment, "trial": unit.trial, "algorithm": alg, "sweep_id": sweep_id,
        "data_version": dv, "code_version": code,
    }
    product = store.write_product(
        unit.experiment, alg, keys[spec.primary], result.maps,
        {"code_version": code, "params": resolved, "run_key": keys[spec.primary], "run_keys": keys,
         "data_version": dv, "created_utc": _utc(), "unit": asdict(unit)},
    )
    n_det = 0
    for v in produced:
        rk = keys[v]
        det_rows = [
            {**common, "radar": unit.radar, "pose": unit.pose, "orientation_deg": unit.orientation_deg, "variant": v,
             "order": d.order, "x_m": d.x_m, "y_m": d.y_m, "score": d.score, "score_unit": d.score_unit, "run_key": rk}
            for d in result.by_variant(v)
        ]
        n_det += len(det_rows)
        rs.write_part(store.loc, "detections", det_rows, sweep_id=sweep_id, algorithm=alg, run_key=rk)
        mrows = [
            {**common, **m, "run_key": rk, "params_json": json.dumps(resolved, sort_keys=True)}
            for m in metric_rows if m["variant"] == v
        ]
        mrows.append({**common, "variant": v, "metric": "seconds", "value": seconds, "unit": "s", "target_id": "all",
                      "run_key": rk, "params_json": json.dumps(resolved, sort_keys=True)})
        rs.write_part(store.loc, "metrics", mrows, sweep_id=sweep_id, algorithm=alg, run_key=rk)
    warnings = list(result.extra.get("warnings", [])) + _extent_warnings(alg, result.maps, truth)
    return {"unit": asdict(unit), "run_keys": {v: keys[v] for v in produced}, "detections": n_det,
            "seconds": seconds, "product": product, "skipped": False, "warnings": warnings}


_EXTENT_PARAMS = {"muldar": "--param grid_x_m=XMIN,XMAX --param grid_y_m=YMIN,YMAX",
                  "mpl": "--param extent_m=XMIN,XMAX,YMIN,YMAX"}


def _extent_warnings(alg: str, maps: xr.Dataset, truth: list[dict]) -> list[str]:
    """A line per scored target outside an image grid (x, y): it cannot be found there, only missed."""
    if alg not in _EXTENT_PARAMS or "x" not in maps.coords or "y" not in maps.coords:
        return []
    x, y = np.asarray(maps["x"].values, float), np.asarray(maps["y"].values, float)
    out = []
    for o in targets(truth):
        pts = outline_points(o)
        inside = (pts[:, 0] >= x.min()) & (pts[:, 0] <= x.max()) & (pts[:, 1] >= y.min()) & (pts[:, 1] <= y.max())
        if not inside.all():
            out.append(f"target {o.get('id')!r} lies {'partly ' if inside.any() else ''}outside the image "
                       f"(x {x.min():.2f}..{x.max():.2f} m, y {y.min():.2f}..{y.max():.2f} m), so its metrics score "
                       f"a miss; widen the grid with {_EXTENT_PARAMS[alg]}")
    return out


def _produced(spec: AlgorithmSpec, result: AlgorithmResult) -> list[str]:
    """The variants a result holds: what the op says, else every Hydra stage, else those with a map."""
    if result.extra.get("variants"):
        return [v for v in spec.variants if v in result.extra["variants"]]
    if spec.name == "hydra":
        return list(spec.variants)
    return [v for v in spec.variants if v in result.maps.data_vars]


def _truth_for(ds: xr.Dataset, trial: str) -> list[dict]:
    for t in json.loads(ds.attrs.get("truth", "[]")):
        if t["trial"] == trial:
            return t["objects"]
    return []


def _utc() -> str:
    from datetime import datetime, timezone

    return datetime.now(timezone.utc).isoformat(timespec="seconds")
