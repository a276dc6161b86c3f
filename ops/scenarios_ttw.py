"""Through-the-wall multi-person scenarios ``ttw-los`` and ``ttw-wall`` (SPEC section 6, TTW paper IV).

Geometry (global frame, metres; interpretation of the paper's Figs. 1-2, which
give no coordinates):

* The X4 radar is translated along the x axis at ``y = 0`` looking along +y
  (pose yaw 90 deg): ``positions=3`` puts it at x = -1, 0, 1 (a 2 m aperture),
  ``positions=5`` at x = -2, -1, 0, 1, 2 (4 m).  With ``rotation=true`` every
  position is captured at 12 orientations 0, 30, ..., 330 deg (SPEC: added to the
  pose yaw); otherwise at orientation 0 only.  Each capture lasts
  ``duration_s`` (30 s, the paper's) at 17 fps; captures follow each other on
  one clock, so people breathe on across captures.
* ``people`` (3-5) sit close together: rest positions drawn in
  x in [-1.1, 1.1] m, y in [2.2, 3.6] m with at least 0.55 m between any two.
* ``ttw-wall`` puts a 25 cm brick wall (effective eps_r 3.0, tan delta 0.02: 12.6 dB two-way loss at normal incidence)
  with its front face at y = 1.2 m between radar and people.  eps_r = 3.0 is
  the effective permittivity of a cored/hollow brick wall; it gives the
  10-20 cm range shift the project asks for (18.3 cm at normal incidence).
  Solid brick (eps_r 4-5) would give 25-31 cm: ``--set wall_eps_r=4.5``.
* Static clutter: the far wall of the room (y = 5.5 m), two side walls, a desk and
  a cabinet as point scatterers, plus TX-RX leakage.
* Multipath (``multipath=true``): each person's first-order bounce off the far
  wall (gamma 0.4) and the side walls at x = +-3 m (gamma 0.3).
* A few frames (``drop_rate``, 0.3 % by default, at least 2) are dropped per
  capture: the written frame counter skips them.

Each capture is one ``xethru-datafloat`` file whose writer arguments are
``frames (n_valid, bins)`` complex and ``frame_counter (n_valid,)``; the
manifest capture options carry ``fps``, ``range_offset_m``, ``bin_length_m``
and ``carrier_hz``.  :func:`simulated_dataset` assembles the same captures
directly into the SPEC section 3 UWB dataset (what ingest gives) for tests and
reproduction without a store.
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from radarflow.ops.scenarios import SimulatedCapture, SimulatedExperiment, register_scenario
from radarflow.ops.uwb_sim import Person, Reflector, Scene, Wall, X4Config, simulate_capture
from radarflow.schemas.datasets import UWB, stamp_attrs

OPTIONS = {
    "positions": "number of radar positions: 3 (2 m aperture) or 5 (4 m); default 3",
    "rotation": "true: 12 orientations x 30 deg at each position; default false",
    "people": "number of seated people, 3..5; default 3",
    "duration_s": "seconds per capture; default 30",
    "trials": "independent scenes (people layouts), one trial each; default 1",
    "background": "true: also write an empty-room capture per position/orientation; default false",
    "wall_eps_r": "wall relative permittivity (ttw-wall); default 3.0",
    "drop_rate": "fraction of frames dropped per capture; default 0.003",
    "multipath": "true: first-order bounces of the people off the room's far and side walls; default true",
}
ROOM_SURFACES = (
    Reflector((0.0, 5.5), -90.0, 0.4),  # far wall (concrete)
    Reflector((-3.0, 0.0), 0.0, 0.3),  # side walls (plasterboard)
    Reflector((3.0, 0.0), 180.0, 0.3),
)
RADAR_NAME = "x4"
CAPTURE_GAP_S = 5.0


def _parse(overrides: dict[str, str]) -> dict:
    def as_bool(k: str, v: str) -> bool:
        if str(v).lower() in ("true", "1", "yes"):
            return True
        if str(v).lower() in ("false", "0", "no"):
            return False
        raise ValueError(f"--set {k}={v!r}: expected true or false")

    def as_num(k: str, v: str, typ):
        try:
            return typ(v)
        except ValueError:
            raise ValueError(f"--set {k}={v!r}: expected a {typ.__name__}") from None

    o = {"positions": 3, "rotation": False, "people": 3, "duration_s": 30.0, "trials": 1, "background": False,
         "multipath": True,
         "wall_eps_r": 3.0, "drop_rate": 0.003, "snr_db": 40.0}
    for k, v in overrides.items():
        if k in ("rotation", "background", "multipath"):
            o[k] = as_bool(k, v)
        elif k in ("positions", "people", "trials"):
            o[k] = as_num(k, v, int)
        elif k in o:
            o[k] = as_num(k, v, float)
        else:
            raise ValueError(f"ttw scenarios have no option {k!r}; valid: {', '.join(sorted(OPTIONS))}, snr_db")
    if o["positions"] not in (3, 5):
        raise ValueError(f"--set positions={o['positions']!r}: valid values are 3 and 5")
    if not 3 <= o["people"] <= 5:
        raise ValueError(f"--set people={o['people']!r}: valid values are 3, 4, 5")
    if not o["duration_s"] > 0:
        raise ValueError(f"--set duration_s={o['duration_s']!r}: must be > 0")
    if o["trials"] < 1:
        raise ValueError(f"--set trials={o['trials']!r}: must be >= 1")
    if not 0 <= o["drop_rate"] < 0.5:
        raise ValueError(f"--set drop_rate={o['drop_rate']!r}: must be in [0, 0.5)")
    return o


def radar_positions(n: int) -> np.ndarray:
    """Radar positions ``(n, 2)``: 1 m apart along x, centred on the origin."""
    return np.stack([np.arange(n) - (n - 1) / 2, np.zeros(n)], -1).astype(float)


def draw_people(rng: np.random.Generator, n: int, *, min_sep_m: float = 0.55) -> list[Person]:
    """``n`` seated people close together, facing the radar line (-y)."""
    pts: list[np.ndarray] = []
    while len(pts) < n:
        cand = np.array([rng.uniform(-1.1, 1.1), rng.uniform(2.2, 3.6)])
        if all(np.linalg.norm(cand - q) >= min_sep_m for q in pts):
            pts.append(cand)
    people = []
    for q in pts:
        people.append(Person(
            x=float(q[0]), y=float(q[1]),
            breath_amp_m=float(rng.uniform(0.003, 0.006)),
            breath_hz=float(rng.uniform(0.15, 0.5)),
            breath_phase=float(rng.uniform(0, 2 * np.pi)),
            rcs_m2=float(rng.uniform(0.3, 0.8)),
            facing_deg=float(-90 + rng.uniform(-20, 20)),
            sway_amp_m=float(rng.uniform(0.001, 0.003)),
            sway_hz=(float(rng.uniform(0.02, 0.08)), float(rng.uniform(0.02, 0.08))),
            sway_phase=(float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(0, 2 * np.pi))),
        ))
    return people


def room_clutter(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Static point clutter of the room: far wall, side walls, a desk and a cabinet."""
    far = np.stack([np.linspace(-2.5, 2.5, 6), np.full(6, 5.5)], -1)
    sides = np.array([[-3.0, 2.0], [-3.0, 4.0], [3.0, 2.5], [3.0, 4.5]])
    furniture = np.array([[-1.8, 4.6], [1.9, 4.2]])
    xy = np.concatenate([far, sides, furniture]) + rng.normal(0, 0.05, (12, 2))
    rcs = np.concatenate([np.full(6, 2.0), np.full(4, 1.0), [3.0, 4.0]]) * rng.uniform(0.5, 1.5, 12)
    return xy, rcs


def _capture_frames(rng: np.random.Generator, n_frames: int, drop_rate: float) -> np.ndarray:
    """Indices (on the frame-counter grid) of the frames that arrive."""
    n_drop = max(2, int(round(drop_rate * n_frames))) if drop_rate > 0 else 0
    n_drop = min(n_drop, n_frames - 2)
    drop = rng.choice(np.arange(1, n_frames - 1), size=n_drop, replace=False) if n_drop else np.array([], int)
    keep = np.ones(n_frames, bool)
    keep[drop] = False
    return np.flatnonzero(keep)


def build_ttw(seed: int, overrides: dict[str, str], *, wall: bool) -> SimulatedExperiment:
    """The TTW experiment for ``seed`` and the ``--set`` overrides (module docstring)."""
    o = _parse(overrides)
    rng = np.random.default_rng(seed)
    cfg = X4Config()
    pos = radar_positions(o["positions"])
    orients = [30.0 * k for k in range(12)] if o["rotation"] else [0.0]
    n_frames = max(int(round(o["duration_s"] * cfg.fps_hz)), 4)
    slab = Wall(offset_m=1.2, thickness_m=0.25, eps_r=o["wall_eps_r"]) if wall else None
    clutter_xy, clutter_rcs = room_clutter(rng)
    name = f"ttw-{'wall' if wall else 'los'}-p{o['positions']}-{'rot' if o['rotation'] else 'norot'}-n{o['people']}-s{seed}"
    options = {"fps": cfg.fps_hz, "range_offset_m": cfg.range_offset_m, "bin_length_m": cfg.bin_length_m,
               "carrier_hz": cfg.carrier_hz, "baseband": True}
    captures, entries, truth = [], [], []
    t_clock = 0.0
    trials = [f"t{i:03d}" for i in range(o["trials"])] + (["bg"] if o["background"] else [])
    for trial in trials:
        people = [] if trial == "bg" else draw_people(rng, o["people"])
        scene = Scene(people, clutter_xy, clutter_rcs, slab, ROOM_SURFACES if o["multipath"] else ())
        if trial != "bg":
            objs = [{"id": f"h{k + 1}", "kind": "human", "x": round(p.x, 4), "y": round(p.y, 4)} for k, p in enumerate(people)]
            if slab is not None:
                objs.append({"id": "wall", "kind": "plane", "material": "brick", "role": "clutter",
                             "points": [[-3.0, slab.offset_m], [3.0, slab.offset_m]]})
            truth.append({"trial": trial, "objects": objs})
        for ip, p in enumerate(pos):
            for orient in orients:
                frames = simulate_capture(scene, p, 90.0 + orient, n_frames, rng=rng, t0_s=t_clock, snr_db=o["snr_db"], cfg=cfg)
                t_clock += n_frames / cfg.fps_hz + CAPTURE_GAP_S
                keep = _capture_frames(rng, n_frames, o["drop_rate"])
                counter0 = int(rng.integers(100, 5000))
                path = f"raw/{trial}/p{ip}_o{int(orient):03d}/xethru_datafloat_20240614_{ip:02d}{int(orient) // 30:02d}00.dat"
                captures.append(SimulatedCapture(
                    format="xethru-datafloat", path=path,
                    arrays={"frames": frames[keep].astype(np.complex64)},
                    writer_kwargs={"frame_counter": (counter0 + keep).astype(np.int64), "baseband": True},
                ))
                entry = {"radar": RADAR_NAME, "pose": ip, "orientation_deg": orient, "trial": trial,
                         "format": "xethru-datafloat", "path": path, "options": dict(options)}
                if trial == "bg":
                    entry["background"] = True
                entries.append(entry)
    manifest = {
        "experiment": name,
        "kind": "uwb",
        "description": (f"simulated TTW multi-person scene ({'25 cm brick wall' if wall else 'line of sight'}), "
                        f"{o['positions']} positions, rotation {o['rotation']}, {o['people']} people, seed {seed}"),
        "radars": [{"name": RADAR_NAME, "model": "xethru-x4m03",
                    "poses": [{"x": float(p[0]), "y": float(p[1]), "yaw_deg": 90.0} for p in pos]}],
        "captures": entries,
        "truth": truth,
    }
    return SimulatedExperiment(manifest=manifest, captures=captures)


@register_scenario("ttw-los", "TTW paper: 3-5 seated people in line of sight of a translated/rotated X4", OPTIONS)
def ttw_los(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    return build_ttw(seed, overrides, wall=False)


@register_scenario("ttw-wall", "TTW paper: 3-5 seated people behind a 25 cm brick wall, translated/rotated X4", OPTIONS)
def ttw_wall(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    return build_ttw(seed, overrides, wall=True)


def simulated_dataset(exp: SimulatedExperiment) -> xr.Dataset:
    """Assemble a simulated TTW experiment into the SPEC section 3 UWB dataset (numpy-backed).

    Frames go onto the frame-counter grid of each capture (NaN rows and
    ``frame_valid = false`` where dropped), padded to the longest capture;
    background captures are left out (trial ``bg``).  This mirrors what ingest of
    the written files gives, without files or a store.
    """
    m = exp.manifest
    caps = [(e, c) for e, c in zip(m["captures"], exp.captures) if not e.get("background")]
    poses = m["radars"][0]["poses"]
    orients = sorted({e["orientation_deg"] for e, _ in caps})
    trials = list(dict.fromkeys(e["trial"] for e, _ in caps))
    grids = [c.writer_kwargs["frame_counter"] - c.writer_kwargs["frame_counter"][0] for _, c in caps]
    n_slow = int(max(g[-1] for g in grids)) + 1
    n_bins = caps[0][1].arrays["frames"].shape[1]
    cell = (1, len(poses), len(orients), len(trials))
    iq = np.full((*cell, n_slow, n_bins), np.nan + 1j * np.nan, np.complex64)
    valid = np.zeros((*cell, n_slow), bool)
    counter = np.full((*cell, n_slow), -1, np.int64)
    captured = np.zeros(cell, bool)
    for (e, c), g in zip(caps, grids):
        idx = (0, e["pose"], orients.index(e["orientation_deg"]), trials.index(e["trial"]))
        iq[idx][g] = c.arrays["frames"]
        valid[idx][g] = True
        counter[idx][g] = c.writer_kwargs["frame_counter"]
        captured[idx] = True
    opt = caps[0][0]["options"]
    dims = ("radar", "pose", "orientation", "trial")
    ds = xr.Dataset(
        {
            "iq": ((*dims, "slow_time", "range_bin"), iq),
            "captured": (dims, captured),
            "frame_valid": ((*dims, "slow_time"), valid),
            "frame_counter": ((*dims, "slow_time"), counter),
            "range_offset_m": (dims, np.full(cell, opt["range_offset_m"])),
            "bin_length_m": (("radar",), [opt["bin_length_m"]]),
            "carrier_hz": (("radar",), [opt["carrier_hz"]]),
            "fps_hz": (("radar",), [opt["fps"]]),
            "pose_xy": (("radar", "pose", "xy"), np.array([[[p["x"], p["y"]] for p in poses]])),
            "pose_yaw_deg": (("radar", "pose"), np.array([[p["yaw_deg"] for p in poses]])),
            "radar_model": (("radar",), np.array([m["radars"][0]["model"]], dtype=object)),
        },
        coords={
            "radar": np.array([m["radars"][0]["name"]], dtype=object),
            "pose": np.arange(len(poses)),
            "orientation": np.asarray(orients, float),
            "trial": np.array(trials, dtype=object),
            "xy": np.array(["x", "y"], dtype=object),
            "slow_time": np.arange(n_slow) / opt["fps"],
            "range_bin": np.arange(n_bins),
        },
        attrs={"schema": UWB.name, "schema_version": 1, "experiment": m["experiment"], "kind": "uwb",
               "truth": json.dumps(m.get("truth", [])), "source": "radarflow.ops.scenarios_ttw.simulated_dataset"},
    )
    return stamp_attrs(ds, UWB)


def truth_xy(exp_or_ds: SimulatedExperiment | xr.Dataset, trial: str) -> np.ndarray:
    """The scored people's rest positions ``(K, 2)`` of ``trial`` (global frame, m)."""
    truth = exp_or_ds.manifest["truth"] if isinstance(exp_or_ds, SimulatedExperiment) else json.loads(exp_or_ds.attrs["truth"])
    for t in truth:
        if t["trial"] == trial:
            return np.array([[o["x"], o["y"]] for o in t["objects"] if o.get("role", "target") == "target"], float)
    raise KeyError(f"no truth for trial {trial!r}; trials with truth: {[t['trial'] for t in truth]}")
