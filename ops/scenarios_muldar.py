"""MULDAR scenarios (MobiSys '26): three AWR2243BOOST radars with separate clocks, MulDar recording folders.

Radars and slots as the public MulDar code (``reference/muldar-code.md``): radar
``idx`` transmits TX0 in slot ``2 idx`` and TX2 in slot ``2 idx + 1``; every
radar receives in every slot; 256 complex samples at 2.15 Msps, slope
38.817 MHz/us, ADC start 7 us, ramp end 128.5 us, idle 15 us, programmed
start frequency 76.01 GHz, 10 ms frames; receive start-frequency offsets
``FREQ_DELTA_SEQ`` (receiving x transmitting radar: radar0 [0, 0.6, 0.4],
radar1 [0.9, 0, 0.5], radar2 [1.2, 1.0, 0] MHz), written to the manifest
option ``rx_start_offsets_hz``.  Clock offsets per chirp as
:func:`radarflow.ops.fmcw_sim.draw_clocks` (1 ns trigger jitter, +-20 kHz CFO).

Table poses: the calibrated poses of paper section 8.3, ``u1 = [0, 0, 90]``,
``u2 = [-0.8296, 0.3203, 38.6789]``, ``u3 = [0.7368, 0.4806, 155.5451]`` as
radars ``idx`` 0, 1, 2 (``--set poses=manual`` writes the paper's hand
measurements ``[0, 0, 90]``, ``[-0.84, 0.32, 30]``, ``[0.79, 0.47, 165]``
instead, for the Fig. 18 robustness study; the physics uses the calibrated ones).  Default 20 frames (the recorder's default is 200).
Double bounce is simulated by default (``--set max_order=3`` adds triple).
"""

from __future__ import annotations

import numpy as np

from radarflow.ops.fmcw_sim import (
    MULDAR_RX_OFFSETS_HZ,
    FmcwChirp,
    RadarPose,
    draw_clocks,
    simulate_multistatic,
)
from radarflow.ops.scenario_tools import (
    COMMON_OPTIONS,
    chirp_kwargs,
    opt_choice,
    opt_float,
    opt_int,
    opt_list,
    rng_for,
)
from radarflow.ops.scenarios import SimulatedCapture, SimulatedExperiment, register_scenario
from radarflow.ops.scene import PointObject, Polyline, Scene, arc, board, build_arrays, rectangle

MODEL = "ti-awr2243boost"
MULDAR_CHIRP = FmcwChirp(76.01e9, 3.8816929e13, 2.15e6, 256, 7e-6, 15e-6, 128.5e-6, frame_period_s=0.01)
TABLE_POSES = ((0.0, 0.0, 90.0), (-0.8296, 0.3203, 38.6789), (0.7368, 0.4806, 155.5451))
RADAR_NAMES = ("radar0", "radar1", "radar2")
PLANAR_CENTRE = (-0.13, 1.41)
PLANAR_LENGTH_M = {"metal": 0.76, "plastic": 0.90, "drywall": 0.85, "wood": 0.865, "fabric": 0.76}
"""Board lengths of the public ``labels.py`` (fabrics as metal)."""
MULDAR_FACET_M = 0.01
OPTIONS = dict(COMMON_OPTIONS, facet_m="facet length (m); default 0.01", jitter_ns="trigger jitter RMS (ns); default 1")
TABLE_OPTIONS = dict(OPTIONS, poses="poses written to the files and manifest: calibrated (default) | manual "
                     "(section 8.3's hand measurements; the physics always uses the calibrated ones)")
MANUAL_POSES = ((0.0, 0.0, 90.0), (-0.84, 0.32, 30.0), (0.79, 0.47, 165.0))
"""MULDAR section 8.3: the uncalibrated, manually measured table poses."""


def _common(overrides: dict[str, str], facet_m: float = MULDAR_FACET_M) -> dict:
    return {
        "frames": opt_int(overrides, "frames", 20, lo=1, hi=10_000),
        "snr_db": opt_float(overrides, "snr_db", 50.0, lo=-20, hi=200),
        "max_order": opt_int(overrides, "max_order", 2, lo=1, hi=3),
        "facet_m": opt_float(overrides, "facet_m", facet_m, lo=0.002, hi=1.0),
        "jitter_ns": opt_float(overrides, "jitter_ns", 1.0, lo=0.0, hi=20.0),
        "poses": opt_choice(overrides, "poses", "calibrated", ("calibrated", "manual")),
    }


def muldar_capture(scene: Scene, poses: list[tuple[float, float, float]], idxs: list[int], trial: str, *, seed: int,
                   opts: dict, experiment: str, pose_index: int = 0,
                   written_poses: list[tuple[float, float, float]] | None = None) -> tuple[SimulatedCapture, dict]:
    """Simulate one MulDar recording (every radar of ``idxs`` at ``poses``); returns capture and manifest entry.

    ``written_poses`` (default ``poses``) go to ``configs.yml``, e.g. hand-measured poses.
    """
    radars = [RadarPose(MODEL, *p) for p in poses]
    slots: list[tuple[int, int] | None] = [None] * 6
    for k, idx in enumerate(idxs):
        slots[2 * idx], slots[2 * idx + 1] = (k, 0), (k, 1)
    offsets = MULDAR_RX_OFFSETS_HZ[np.ix_(idxs, idxs)]
    rng = rng_for(seed, experiment, trial, str(pose_index))
    clocks = draw_clocks(radars, MULDAR_CHIRP, offsets, rng, jitter_s=opts["jitter_ns"] * 1e-9)
    sa = build_arrays(Scene(scene.objects, opts["facet_m"]), seed=seed)
    iqs, _ = simulate_multistatic(sa, radars, MULDAR_CHIRP, slots, clocks, n_frames=opts["frames"], rng=rng,
                                  snr_db=opts["snr_db"], max_order=opts["max_order"])
    path = f"raw/{trial}"
    names = [RADAR_NAMES[i] for i in idxs]
    sim = SimulatedCapture(
        format="muldar", path=path, arrays={f"radar_{idx}": iq for idx, iq in zip(idxs, iqs)},
        writer_kwargs={"chirp": chirp_kwargs(MULDAR_CHIRP),
                       "poses": [tuple(map(float, p)) for p in (written_poses or poses)],
                       "names": names},
    )
    entry = {"pose": pose_index, "orientation_deg": 0.0, "trial": trial, "format": "muldar", "path": path,
             "options": {"rx_start_offsets_hz": offsets.tolist()}}
    return sim, entry


def _experiment(name: str, description: str, radars_poses: list[list[tuple[float, float, float]]], idxs: list[int],
                entries: list[dict], truth: list[dict], caps: list[SimulatedCapture]) -> SimulatedExperiment:
    radars = []
    for k, idx in enumerate(idxs):
        radars.append({"name": RADAR_NAMES[idx], "model": MODEL,
                       "poses": [{"x": float(p[k][0]), "y": float(p[k][1]), "yaw_deg": float(p[k][2])} for p in radars_poses]})
    manifest = {"experiment": name, "kind": "fmcw", "description": description, "radars": radars,
                "captures": entries, "truth": truth}
    return SimulatedExperiment(manifest, caps)


def _table_trials(name: str, description: str, trials: list[tuple[str, Scene]], seed: int, opts: dict) -> SimulatedExperiment:
    caps, entries, truth = [], [], []
    idxs = [0, 1, 2]
    written = list(MANUAL_POSES if opts["poses"] == "manual" else TABLE_POSES)
    for trial, scene in trials:
        sim, entry = muldar_capture(scene, list(TABLE_POSES), idxs, trial, seed=seed, opts=opts, experiment=name,
                                    written_poses=written)
        caps.append(sim)
        entries.append(entry)
        truth.append({"trial": trial, "objects": scene.truth()})
    return _experiment(name, description + ("" if opts["poses"] == "calibrated" else " (manual poses)"), [written],
                       idxs, entries, truth, caps)


def _trial_name(prefix: str, value: float) -> str:
    sign = "m" if value < 0 else "p"
    return f"{prefix}{sign}{abs(value):g}".replace(".", "_")


@register_scenario(
    "muldar-planar",
    "a board (metal, plastic, wood, fabric or drywall) at the table centre, one trial per rotation -45..45 deg",
    dict(TABLE_OPTIONS, material="metal (default) | plastic | wood | fabric | drywall",
         angles="rotation angles in deg, 'a,b' or 'start:stop:step' (default -45:45:5)"),
)
def muldar_planar(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """MULDAR Figs. 14(a), 16, 17: a planar board rotated about its centre (-0.13, 1.41).

    Lengths per material from the public labels (metal 0.76, plastic 0.90,
    drywall 0.85, wood 0.865, fabric 0.76 m); 0 deg is parallel to x (facing
    the radars), positive counter-clockwise.  Estimate: boards are 0.6 m tall.
    """
    opts = _common(overrides)
    mat = opt_choice(overrides, "material", "metal", tuple(PLANAR_LENGTH_M))
    angles = opt_list(overrides, "angles", list(np.arange(-45.0, 46.0, 5.0)))
    trials = [(_trial_name("a", a), Scene((board("board", PLANAR_CENTRE, PLANAR_LENGTH_M[mat], a, mat),))) for a in angles]
    return _table_trials("muldar-planar", f"MULDAR planar {mat} board rotated {angles[0]:g}..{angles[-1]:g} deg",
                         trials, seed, opts)


@register_scenario(
    "muldar-curve",
    "curved metal sheets (arc length 0.75 m) of curvature +-1..+-5 per m, one trial per curvature",
    dict(TABLE_OPTIONS, curvatures="curvatures in 1/m (default -5,-4,-3,-2,-1,1,2,3,4,5)"),
)
def muldar_curve(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """MULDAR Figs. 14(b), 16: circular metal arcs of arc length 0.75 m, radius 1 / |kappa|.

    As the public ``curvature_gt_pc``: ``kappa > 0`` has its apex at (-0.13,
    0.93), nearest the radars, ends bending away (convex toward the radars);
    ``kappa < 0`` its apex at (-0.13, 1.12), farthest, ends bending toward the radars.
    """
    opts = _common(overrides)
    kappas = opt_list(overrides, "curvatures", [-5, -4, -3, -2, -1, 1, 2, 3, 4, 5])
    if any(k == 0 for k in kappas):
        raise ValueError("--set curvatures: 0 is a flat board; use muldar-planar")
    trials = []
    for k in kappas:
        if k > 0:
            obj = arc("sheet", (-0.13, 0.93), 1 / k, 0.75, bulge=-1.0)
        else:
            obj = arc("sheet", (-0.13, 1.12), 1 / abs(k), 0.75, bulge=+1.0)
        trials.append((_trial_name("k", k), Scene((obj,))))
    return _table_trials("muldar-curve", "MULDAR curved metal sheets", trials, seed, opts)


def objects_scene() -> Scene:
    """MULDAR Fig. 14(c) table objects (estimated layout) with a ghost-producing metal reflector.

    A cardboard box (0.30 x 0.20 m), a tripod (metal, 2 cm legs), an open laptop
    (0.33 m aluminium lid), a plastic bottle, and a 0.5 m metal plate at
    (0.45, 1.60) angled 30 deg: monostatic radar -> object -> plate -> radar
    paths put ghosts behind the objects.
    """
    return Scene((
        rectangle("box", (-0.45, 1.05), (0.30, 0.20), 20.0, material="cardboard", height=0.3),
        PointObject("tripod", "tripod", 0.15, 1.25),
        board("laptop", (-0.10, 1.45), 0.33, -15.0, "metal", height=0.22),
        PointObject("bottle", "bottle", 0.30, 0.95),
        board("reflector", (0.45, 1.60), 0.50, 30.0, "metal", height=0.4),
    ))


@register_scenario("muldar-objects", "everyday objects on the table and a ghost-producing metal reflector", TABLE_OPTIONS)
def muldar_objects(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """MULDAR Fig. 14(c): box, tripod, laptop, bottle and a metal reflector (:func:`objects_scene`)."""
    opts = _common(overrides)
    return _table_trials("muldar-objects", "MULDAR table objects with a ghost-producing reflector",
                         [("t000", objects_scene())], seed, opts)


GHOST_XY = (-0.2, 1.6)
"""Where the ``muldar-ghost`` corner puts its monostatic double-bounce ghost: the boards' virtual apex."""


def ghost_scene(apex: tuple[float, float] = GHOST_XY, *, opening_deg: float = -70.0, gap_m: float = 0.2,
                board_m: float = 0.3) -> Scene:
    """MULDAR section 6.5 / Fig. 12: two metal boards at right angles that do not touch (estimated layout).

    The boards' planes meet at ``apex``; each board runs from ``gap_m`` to ``gap_m + board_m``
    along its arm, and the corner opens towards ``opening_deg`` (the bisector's heading, -70 deg:
    towards the table radars).  A 90 deg dihedral returns radar -> board -> board -> radar back to
    its own transmitter from any direction inside the opening, with the length of a reflector at
    the apex: a virtual source shared by every monostatic radar (reciprocity), in empty space.
    A bistatic pair receives it only when both boards are tangent to the pair's ellipse, which this
    right angle sends back to the transmitter instead.  Each board is nearly edge-on to the
    monostatic radars (invisible to Mono, paper section 3.1); one is seen by a bistatic pair.
    """
    objs = []
    for k, side in enumerate((-1.0, 1.0)):
        ang = np.deg2rad(opening_deg + side * 45.0)
        u = np.array([np.cos(ang), np.sin(ang)])
        centre = np.asarray(apex, float) + (gap_m + board_m / 2) * u
        objs.append(board(f"board{k}", (float(centre[0]), float(centre[1])), board_m, float(np.rad2deg(ang)), "metal"))
    return Scene(tuple(objs))


@register_scenario("muldar-ghost", "two metal boards at right angles with a gap: a monostatic multipath ghost at "
                   "their virtual corner (section 6.5)", TABLE_OPTIONS)
def muldar_ghost(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """MULDAR section 6.5 / Fig. 12: the ghost of :func:`ghost_scene` at :data:`GHOST_XY` (double bounce, order 2)."""
    opts = _common(overrides)
    return _table_trials("muldar-ghost", "MULDAR multipath ghost of an open metal corner", [("t000", ghost_scene())],
                         seed, opts)


@register_scenario(
    "muldar-corridor",
    "three radars imaging a corridor corner (drywall walls), or a circular pillar",
    dict(TABLE_OPTIONS, layout="corner (default) | pillar"),
)
def muldar_corridor(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """MULDAR Fig. 19(a): corridor scenes with the table poses (the paper gives none for the corridor); 3 cm facets.

    Estimates: ``corner`` - far wall y = 2.4 m from x = -2.5 to 1.2, right wall
    x = 1.2 m from y = -0.8 to 2.4 (an inner corner at (1.2, 2.4));
    ``pillar`` - a 0.3 m radius concrete pillar at (-0.1, 1.8) before a far wall at y = 3.0.
    """
    opts = _common(overrides, facet_m=0.03)
    layout = opt_choice(overrides, "layout", "corner", ("corner", "pillar"))
    if layout == "corner":
        scene = Scene((Polyline("corner", "wall", ((-2.5, 2.4), (1.2, 2.4), (1.2, -0.8)), "drywall", 2.5),))
    else:
        scene = Scene((PointObject("pillar", "pillar", -0.1, 1.8, material="concrete", radius=0.3, truth_kind="circle"),
                       Polyline("wall", "wall", ((-2.5, 3.0), (2.5, 3.0)), "drywall", 2.5, "clutter")))
    return _table_trials("muldar-corridor", f"MULDAR corridor ({layout})", [("t000", scene)], seed, opts)


CAR_VIEWS = (
    # name, radar0 pose, radar2 pose, translation (public evaluations/car/car_labels.py)
    ("v0-left-side", (0.0, 0.0, 140.73), (-2.3354, 0.1474, 36.25), (0.0, -1.66)),
    ("v1-left-back-corner", (0.0, 0.0, 154.7), (-2.12079, -0.9976, 79.0), (1.853, -1.0175)),
    ("v2-back-corner", (0.0, 0.0, 169.8), (-1.5338, -1.3323, 99.0), (3.048, -0.285)),
    ("v3-back", (0.0, 0.0, 209.2), (-0.1622, -2.5277, 139.3), (2.8722, 2.033)),
)


def car_scene() -> Scene:
    """A parked car in the car frame of ``car_labels.py`` (estimate): a 4.6 x 1.8 m metal body, corners 0.4 m,
    centred on (-0.7, 0.0), its left side facing -y and its back +x, as the four views' radar poses suggest."""
    return Scene((rectangle("car", (-0.7, 0.0), (4.6, 1.8), 0.0, material="metal", height=1.0, corner_m=0.4),))


@register_scenario(
    "muldar-car",
    "two radars (idx 0 and 2) viewing a parked car from four viewpoints (one pose and trial per view)",
    dict(OPTIONS, views="how many of the 4 views (default 4)"),
)
def muldar_car(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """MULDAR Fig. 19(b): radars ``idx`` 0 and 2 only (slots 2, 3 silent), poses of ``car_labels.py`` plus
    their ``translation_from_car``, in the car frame; one pose index and one trial per view."""
    opts = _common(overrides, facet_m=0.03)
    n_views = opt_int(overrides, "views", 4, lo=1, hi=4)
    scene = car_scene()
    idxs = [0, 2]
    caps, entries, truth, all_poses = [], [], [], []
    for v, (name, p0, p2, t) in enumerate(CAR_VIEWS[:n_views]):
        poses = [(p0[0] + t[0], p0[1] + t[1], p0[2]), (p2[0] + t[0], p2[1] + t[1], p2[2])]
        sim, entry = muldar_capture(scene, poses, idxs, name, seed=seed, opts=opts, experiment="muldar-car", pose_index=v)
        caps.append(sim)
        entries.append(entry)
        truth.append({"trial": name, "objects": scene.truth()})
        all_poses.append(poses)
    return _experiment("muldar-car", "MULDAR car: two radars, four viewpoints", all_poses, idxs, entries, truth, caps)


__all__ = ["CAR_VIEWS", "GHOST_XY", "MULDAR_CHIRP", "PLANAR_LENGTH_M", "TABLE_POSES", "car_scene", "ghost_scene",
           "muldar_capture", "objects_scene"]
