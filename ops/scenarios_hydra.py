"""Hydra scenarios (Mehrotra et al., MobiCom '24): TI AWR2243 cascade with frame-based TX beamforming.

Every scenario puts the cascade at the origin looking along +y (``yaw_deg =
90``), steers its 9 azimuth TX (TX4..TX12, 6-bit phase shifters) to each angle
of a beam sweep (one ``tx_config`` per angle, manifest option
``beam_azimuth_deg``) and writes ``ti-cascade`` captures.  Chirp: slope 79
MHz/us and 40 us ramps (paper section 5.1); 256 complex samples at 8 Msps from
5 us (estimate: 2.53 GHz sampled bandwidth, 5.9 cm range bins, matching the
paper's 6 cm grid), start 77 GHz.  The paper records 10 frames of 64 chirps
and averages them; the defaults here are 2 frames of 8 chirps to keep the
files small (``--set frames=10 chirps=64`` restores the paper's numbers).

``--set tx=tdm`` records the same scene with the cascade in TDM-MIMO mode
instead (TX4..TX12 one at a time, legacy frame, ``tx_order`` in the files; the
beam sweep is ignored): what a cascade usually records, and what Hydra then
images as the 86-element virtual array (``tx_combine=auto``).

Truth: humans and cylinders are ``target``; a target is ``beyond_fov`` when it
lies outside the transmit main lobe (first nulls) of every beam of its capture.
In TDM mode there is no beam: a target is ``beyond_fov`` when it stands behind
the array plane or an opaque object blocks its leg to the radar.
Walls and boards are ``reflector``/``clutter``.

Geometry, from the paper's text (the figures are not available as numbers;
every other number is an estimate written in each scenario's docstring):
Fig. 9 H1 (2.5 m, -15 deg), H2 (2.5 m, +30 deg); Fig. 14(b) reflector at
(2.5 m, 0 deg); Fig. 17 reflector sites (2, 0), (1, 30), (2, 30), (2, -15),
(3, -15), (2, 15) and the beam-sweep set (2, 0), (2, 30), (2, -15), (2, -45)
(range m, azimuth deg); 18 human positions outside [-60, 60] deg; Fig. 14(a)
reflector ranges 1.22..6.1 m in 0.61 m steps with the human at (2 sqrt 2 m,
-45 deg); Fig. 14(e) cylinder-1 cases and cylinder-2 angles -80..80 deg.
"""

from __future__ import annotations

import numpy as np

from radarflow.ops.fmcw_sim import FmcwChirp, RadarCapture, RadarPose, main_lobe_contains, simulate_radar, tdm_weights
from radarflow.ops.scenario_tools import (
    COMMON_OPTIONS,
    chirp_kwargs,
    grid,
    opt_choice,
    opt_float,
    opt_int,
    opt_list,
    polar,
    rng_for,
)
from radarflow.ops.scenarios import SimulatedCapture, SimulatedExperiment, register_scenario
from radarflow.ops.scene import (
    KIND_DEFAULTS,
    MATERIALS,
    PointObject,
    Polyline,
    Scene,
    board,
    build_arrays,
    leg_transmission,
)
from radarflow.schemas.conventions import CASCADE_PHASE_STEP_DEG, C, element_table, steering_weights
from radarflow.schemas.scene import EXTENDED_KINDS, SceneObject, SceneSpec

MODEL = "ti-awr2243-cascade"
HYDRA_CHIRP = FmcwChirp(77e9, 79e12, 8e6, 256, 5e-6, 5e-6, 40e-6, frame_period_s=0.1)
BF_TX = tuple(range(3, 12))
"""TX4..TX12: the 9 azimuth TX that beamform."""
RADAR = RadarPose(MODEL, 0.0, 0.0, 90.0)
HYDRA_FACET_M = 0.05
OPTIONS = dict(COMMON_OPTIONS, chirps="chirps (loops) per beam and frame; default 8", facet_m="facet length (m); default 0.05",
               breathing_mm="peak-to-peak chest motion of every human (mm, 0.15-0.5 Hz, own phase); default 0 (static)",
               tx="beams (default: TX beamforming over the scenario's sweep) | tdm (TDM MIMO: TX4..TX12 one at a time, "
                  "the sweep ignored)")


def beam_weights(beams_deg: list[float], chirp: FmcwChirp = HYDRA_CHIRP) -> np.ndarray:
    """TX weights (n_beam, 12) steering TX4..TX12 to each angle, quantised to 5.625 deg (SPEC section 1)."""
    y = element_table(MODEL).tx_pos[:, 1]
    w = np.zeros((len(beams_deg), 12), complex)
    idx = np.asarray(BF_TX)
    for c, b in enumerate(beams_deg):
        w[c, idx] = steering_weights(y[idx], b, C / chirp.centre_freq_hz, phase_step_deg=CASCADE_PHASE_STEP_DEG)
    return w


def _common(overrides: dict[str, str]) -> dict:
    return {
        "frames": opt_int(overrides, "frames", 2, lo=1, hi=1000),
        "chirps": opt_int(overrides, "chirps", 8, lo=1, hi=512),
        "snr_db": opt_float(overrides, "snr_db", 50.0, lo=-20, hi=200),
        "max_order": opt_int(overrides, "max_order", 3, lo=1, hi=3),
        "facet_m": opt_float(overrides, "facet_m", HYDRA_FACET_M, lo=0.005, hi=1.0),
        "breathing_mm": opt_float(overrides, "breathing_mm", 0.0, lo=0.0, hi=50.0),
        "tx": opt_choice(overrides, "tx", "beams", ("beams", "tdm")),
    }


def breathing(scene: Scene, sa_obj: np.ndarray, sa_is_facet: np.ndarray, n_frames: int, frame_period_s: float,
              peak_to_peak_m: float, seed: int, *keys: str) -> dict[int, np.ndarray]:
    """Per-frame radius change (m) of every human: ``A/2 sin(2 pi f t + phi)``, ``f ~ U(0.15, 0.5)`` Hz, own phase."""
    out = {}
    if peak_to_peak_m <= 0:
        return out
    t = np.arange(n_frames) * frame_period_s
    for oi, o in enumerate(scene.objects):
        if isinstance(o, PointObject) and o.kind == "human":
            rng = rng_for(seed, *keys, o.id, "breathing")
            f, phi = rng.uniform(0.15, 0.5), rng.uniform(0, 2 * np.pi)
            s = int(np.nonzero((sa_obj == oi) & ~sa_is_facet)[0][0])
            out[s] = 0.5 * peak_to_peak_m * np.sin(2 * np.pi * f * t + phi)
    return out


def cascade_capture(scene: Scene, beams_deg: list[float], trial: str, *, seed: int, opts: dict,
                    experiment: str, background: bool = False, reuse: RadarCapture | None = None
                    ) -> tuple[SimulatedCapture, dict, RadarCapture]:
    """Simulate one cascade capture of ``scene``, beam-swept over ``beams_deg`` (or TDM MIMO with
    ``opts["tx"] == "tdm"``); returns the capture, its manifest entry and the simulator's
    :class:`~radarflow.ops.fmcw_sim.RadarCapture` (``reuse``: see :func:`simulate_radar`)."""
    tdm = opts.get("tx", "beams") == "tdm"
    sa = build_arrays(Scene(scene.objects, opts["facet_m"]), seed=seed)
    motion = breathing(scene, sa.obj, sa.is_facet, opts["frames"], HYDRA_CHIRP.frame_period_s,
                       opts.get("breathing_mm", 0.0) * 1e-3, seed, experiment, trial)
    weights = tdm_weights(12, list(BF_TX)) if tdm else beam_weights(beams_deg)
    cap = simulate_radar(sa, RADAR, HYDRA_CHIRP, weights, n_frames=opts["frames"],
                         n_chirps=opts["chirps"], rng=rng_for(seed, experiment, trial), snr_db=opts["snr_db"],
                         max_order=opts["max_order"], reuse=reuse, motion=motion)
    path = f"raw/{trial}"
    mode = {"mode": "tdm", "tx_order": list(BF_TX)} if tdm else {"mode": "beamforming", "beam_azimuth_deg": list(beams_deg)}
    sim = SimulatedCapture(format="ti-cascade", path=path, arrays={"iq": cap.iq},
                           writer_kwargs={"chirp": chirp_kwargs(HYDRA_CHIRP), **mode})
    entry = {"radar": "cascade", "pose": 0, "orientation_deg": 0.0, "trial": trial, "format": "ti-cascade",
             "path": path, "options": {} if tdm else {"beam_azimuth_deg": [float(b) for b in beams_deg]}}
    if background:
        entry["background"] = True
    return sim, entry, cap


def _beyond(scene: Scene, beams: list[float], tx: str = "beams") -> dict[str, bool]:
    """``beyond_fov`` per target: outside the TX main lobe of every beam; in TDM mode (no beam, every
    element lights the whole half-plane in front) behind the array plane or with its direct leg to the
    radar blocked (one-way transmission below 0.5, so a thin dielectric wall does not block)."""
    targets = [o for o in scene.objects if isinstance(o, PointObject) and o.role == "target"]
    if not targets:
        return {}
    xy = np.array([[o.x, o.y] for o in targets])
    if tx != "tdm":
        return {o.id: not bool(inside) for o, inside in zip(targets, main_lobe_contains(RADAR, beams, xy, HYDRA_CHIRP))}
    sa = build_arrays(scene)
    own = np.full(len(xy), -1)  # each target's own circle (if it is one) never blocks its own leg
    if len(sa.circ_c):
        d = np.linalg.norm(sa.circ_c[None] - xy[:, None], axis=-1)
        own = np.where(d.min(axis=1) < 1e-6, d.argmin(axis=1), -1)
    amp, _ = leg_transmission(sa, np.repeat([[RADAR.x, RADAR.y]], len(xy), axis=0), xy, skip_circ_b=own)
    behind = np.abs(RADAR.azimuth_deg(xy)) >= 90
    return {o.id: bool(b or a < 0.5) for o, b, a in zip(targets, behind, amp)}


def _experiment(name: str, description: str, entries: list[dict], truth: list[dict], caps: list[SimulatedCapture]
                ) -> SimulatedExperiment:
    manifest = {
        "experiment": name,
        "kind": "fmcw",
        "description": description,
        "radars": [{"name": "cascade", "model": MODEL, "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}],
        "captures": entries,
        "truth": truth,
    }
    return SimulatedExperiment(manifest, caps)


def _run_trials(name: str, description: str, trials: list[tuple[str, Scene, bool]], beams: list[float], seed: int,
                opts: dict, env: Scene | None = None) -> SimulatedExperiment:
    """Simulate every trial; with ``env`` (the objects every trial's scene starts with) the empty scene's
    paths are evaluated once and each trial only adds what its extra objects change."""
    caps, entries, truth = [], [], []
    base = None
    if env is not None and env.objects:
        once = dict(opts, frames=1, chirps=1)
        base = cascade_capture(env, beams, "env", seed=seed, opts=once, experiment=name)[2]
    for trial, scene, bg in trials:
        reuse = base if base is not None and scene.objects[: len(env.objects)] == env.objects else None
        sim, entry, _ = cascade_capture(scene, beams, trial, seed=seed, opts=opts, experiment=name, background=bg,
                                        reuse=reuse)
        caps.append(sim)
        entries.append(entry)
        if not bg:
            truth.append({"trial": trial, "objects": scene.truth(_beyond(scene, beams, opts.get("tx", "beams")))})
    return _experiment(name, description, entries, truth, caps)


# -- Fig. 9 -------------------------------------------------------------------------------------------
@register_scenario(
    "hydra-fig9",
    "two humans at 2.5 m, beam on H1 (-15 deg), H2 (+30 deg) outside the beam; H1 can be a whiteboard or brick pillar",
    dict(OPTIONS, reflector="what stands at H1: human (default) | whiteboard | pillar"),
)
def hydra_fig9(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 9: double-bounce sensing of a human outside the transmit beam (scenario S1, a large hall).

    H1 at (2.5 m, -15 deg) and H2 at (2.5 m, +30 deg) from the paper; the beam
    points at H1.  Estimates: the whiteboard is 0.9 m x 0.6 m facing the
    radar, the brick pillar a 0.2 m radius circle, the hall has no walls within
    the 15 m unambiguous range.
    """
    opts = _common(overrides)
    refl = opt_choice(overrides, "reflector", "human", ("human", "whiteboard", "pillar"))
    h1, h2 = polar(2.5, -15.0), polar(2.5, 30.0)
    if refl == "human":
        first = PointObject("h1", "human", *h1)
    elif refl == "whiteboard":
        facing = np.rad2deg(np.arctan2(h1[1], h1[0])) + 90.0
        first = board("whiteboard", h1, 0.9, facing, "whiteboard", role="reflector")
    else:
        first = PointObject("pillar", "pillar", *h1, radius=0.2, role="reflector", truth_kind="circle")
    scene = Scene((first, PointObject("h2", "human", *h2)))
    return _run_trials("hydra-fig9", f"Hydra Fig. 9, reflector at H1: {refl}", [("t000", scene, False)], [-15.0], seed, opts)


# -- Fig. 10 / Fig. 12(a): U-shaped staircase ------------------------------------------------------------
def u_staircase() -> Scene:
    """The U-shaped staircase bend of scenario S3 (estimated geometry, concrete walls).

    Flight 1 (the radar's, x in [-0.7, 1.1]) and flight 2 (x in [1.3, 3.1]) run
    along +y from y = -0.5, separated by a 0.2 m thick central wall up to
    y = 2.6; the landing spans y in [2.6, 4.2] with its back wall at y = 4.2.
    Step risers are not modelled (they lie mostly below/above the 1 m radar
    height in 3-D).
    """
    walls = (
        Polyline("wall-left", "wall", ((-0.7, -0.5), (-0.7, 4.2)), "concrete", 2.5, "clutter"),
        Polyline("wall-landing", "wall", ((-0.7, 4.2), (3.1, 4.2)), "concrete", 2.5, "clutter"),
        Polyline("wall-right", "wall", ((3.1, 4.2), (3.1, -0.5)), "concrete", 2.5, "clutter"),
        Polyline("divider", "polyline", ((1.1, -0.5), (1.1, 2.6), (1.3, 2.6), (1.3, -0.5)), "concrete", 1.2, "clutter"),
    )
    return Scene(walls)


@register_scenario(
    "hydra-fig10",
    "around-corner human at a U-shaped staircase bend (triple bounce), with an empty-scene background capture",
    dict(OPTIONS, beams="beam angles, 'a,b,c' or 'start:stop:step' (default -30:30:10)"),
)
def hydra_fig10(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 10: radar and human on opposite flights of a U-shaped staircase (scenario S3).

    The radar sweeps [-30, 30] deg (paper); the human stands on flight 2 at
    (2.2, 1.2) (estimate), hidden behind the central wall.  Trial ``bg`` is
    the empty staircase (``background: true``) for the paper's background
    subtraction.
    """
    opts = _common(overrides)
    beams = opt_list(overrides, "beams", list(np.arange(-30.0, 31.0, 10.0)))
    stair = u_staircase()
    scene = stair + Scene((PointObject("human", "human", 2.2, 1.2),))
    return _run_trials("hydra-fig10", "Hydra Fig. 10: around-corner human at a U-shaped staircase",
                       [("t000", scene, False), ("bg", stair, True)], beams, seed, opts, env=stair)


# -- Fig. 11 ------------------------------------------------------------------------------------------------
@register_scenario(
    "hydra-fig11",
    "three metal cylinders: C1 in the beam, C2 outside it (double bounce), C3 behind the radar (triple bounce)",
    OPTIONS,
)
def hydra_fig11(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 11: behind-the-radar sensing (scenario S1).

    Estimates: C1 at (2.0 m, 0 deg) in the beam, C2 at (2.0 m, -40 deg),
    C3 behind the radar at (1.5 m, 150 deg); cylinders 5 cm radius, 0.6 m tall.
    """
    opts = _common(overrides)
    scene = Scene((
        PointObject("c1", "cylinder", *polar(2.0, 0.0)),
        PointObject("c2", "cylinder", *polar(2.0, -40.0)),
        PointObject("c3", "cylinder", *polar(1.5, 150.0)),
    ))
    return _run_trials("hydra-fig11", "Hydra Fig. 11: three metal cylinders, C3 behind the radar",
                       [("t000", scene, False)], [0.0], seed, opts)


# -- Fig. 12 ------------------------------------------------------------------------------------------------
def _grid_trials(env: Scene, points: list[tuple[float, float]], overrides: dict[str, str] | None = None
                 ) -> list[tuple[str, Scene, bool]]:
    """One trial per grid point, plus the empty scene as trial ``bg`` when ``--set background=true``."""
    trials = [(f"t{i:03d}", env + Scene((PointObject("human", "human", x, y),)), False) for i, (x, y) in enumerate(points)]
    if opt_choice(overrides or {}, "background", "false", ("true", "false")) == "true":
        trials.append(("bg", env, True))
    return trials


GRID_OPTIONS = dict(OPTIONS, grid_step_m="human grid spacing (m); larger means fewer trials",
                    background="true | false (default): also capture the empty scene as trial bg, subtracted in the "
                               "multi-bounce stages")


@register_scenario(
    "hydra-fig12-setup1",
    "Fig. 12(a): human on a grid behind the staircase's central wall, beams [-30, 30] deg, one trial per position",
    GRID_OPTIONS,
)
def hydra_fig12_setup1(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 12(a), setup 1 (scenario S3): the human on flight 2 of :func:`u_staircase`.

    Estimated grid: x in [1.6, 2.8], y in [0.2, 2.2] every ``grid_step_m``
    (default 0.6 m: 3 x 4 = 12 positions); beams -30..30 deg every 10 deg.
    """
    opts = _common(overrides)
    step = opt_float(overrides, "grid_step_m", 0.6, lo=0.05, hi=10)
    pts = grid((1.6, 2.8), (0.2, 2.2), step)
    beams = list(np.arange(-30.0, 31.0, 10.0))
    return _run_trials("hydra-fig12-setup1", "Hydra Fig. 12(a): around-corner grid at a U-shaped staircase",
                       _grid_trials(u_staircase(), pts, overrides), beams, seed, opts, env=u_staircase())


@register_scenario(
    "hydra-fig12-setup2",
    "Fig. 12(b): human on a grid around a wall corner, a metal trashcan at 0 deg as the reflector",
    GRID_OPTIONS,
)
def hydra_fig12_setup2(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 12(b), setup 2 (scenario S2, lobby): around-corner with a small reflector.

    Estimates: a drywall wall from (0.6, 0.1) to (0.6, 1.8) hides the grid
    x in [1.2, 2.4], y in [0.8, 2.0] (step 0.6 m: 9 positions) from the radar;
    the trashcan at (0, 3.0) sees every grid point; beam 0 deg.
    """
    opts = _common(overrides)
    step = opt_float(overrides, "grid_step_m", 0.6, lo=0.05, hi=10)
    env = Scene((
        Polyline("wall", "wall", ((0.6, 0.1), (0.6, 1.8)), "drywall", 2.5, "clutter"),
        PointObject("trashcan", "trashcan", 0.0, 3.0, role="reflector"),
    ))
    return _run_trials("hydra-fig12-setup2", "Hydra Fig. 12(b): around a corner via a metal trashcan",
                       _grid_trials(env, grid((1.2, 2.4), (0.8, 2.0), step), overrides), [0.0], seed, opts, env=env)


@register_scenario(
    "hydra-fig12-setup3",
    "Fig. 12(c): human on a grid in front of and behind the radar, a metal trashcan at 0 deg",
    GRID_OPTIONS,
)
def hydra_fig12_setup3(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 12(c), setup 3 (scenario S5, an outdoor terrace).

    Estimates: trashcan at (0, 2.5) (as Fig. 14(b)); grid x in {-2.0, -1.2}
    and {1.2, 2.0}, y in [-1.6, 2.4] every ``grid_step_m`` (default 0.8 m:
    24 positions), in front of and behind the radar; beam 0 deg.
    """
    opts = _common(overrides)
    step = opt_float(overrides, "grid_step_m", 0.8, lo=0.05, hi=10)
    pts = [p for p in grid((-2.0, 2.0), (-1.6, 2.4), step) if abs(p[0]) >= 1.2 - 1e-9]
    env = Scene((PointObject("trashcan", "trashcan", 0.0, 2.5, role="reflector"),))
    return _run_trials("hydra-fig12-setup3", "Hydra Fig. 12(c): front and behind the radar via a metal trashcan",
                       _grid_trials(env, pts, overrides), [0.0], seed, opts, env=env)


# -- Figs. 14-16: single-reflector microbenchmarks ------------------------------------------------------------
FIG14_REFLECTORS = ("trashcan", "human", "chair")


def _fig14_reflector(kind: str, xy: tuple[float, float], psi_deg: float = 0.0) -> PointObject | Polyline:
    """A reflector of Fig. 14 at ``xy``; boards (whiteboard, plywood) 0.6 m wide with normal turned ``psi_deg``
    from the radar toward +x (Fig. 14(d): 0 faces the radar, 45 mirrors the radar onto the human at (2, 2))."""
    if kind in ("whiteboard", "plywood"):
        along = np.rad2deg(np.arctan2(xy[1], xy[0])) + 90.0 + psi_deg  # tangent turns with the normal
        return board("reflector", xy, 0.6, along, "whiteboard" if kind == "whiteboard" else "plywood", role="reflector")
    return PointObject("reflector", kind, *xy, role="reflector")


@register_scenario(
    "hydra-fig14",
    "single-reflector microbenchmarks (Figs. 14-16): material x range, grids, extended reflectors, orientation, beam direction",
    dict(OPTIONS, setup="a (default) | b | c | d | e, the panels of Fig. 14",
         reflector="a, b: trashcan | human | chair; c: cabinet | glass; d: human | whiteboard | plywood",
         case="e: 0 (3.5 m, -10 deg), 1 (2.5 m, 0 deg), 2 (1.5 m, 20 deg)",
         grid_step_m="b, c: human grid spacing (m)"),
)
def hydra_fig14(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 14 setups (section 5.4), one trial per swept value.

    * ``a``: reflector at 0 deg moved from 1.22 to 6.1 m in 0.61 m steps, the
      human at (2 sqrt 2 m, -45 deg) (paper); beam 0 deg.  A last trial
      ``human-only`` holds the human alone: subtracting it from a trial leaves
      the paths that involve the reflector, which is how ``reproduce hydra``
      reads the double-bounce RSS of Fig. 16(a) free of the human's own
      single-bounce return (which otherwise leaks into the eq. 9 map).
    * ``b``: reflector fixed at (2.5 m, 0 deg) (paper), the human on a grid
      x in {-2.0, -1.4, 1.4, 2.0}, y in [1.0, 3.0] (estimate); beam 0 deg.
    * ``c``: extended reflectors swept by beams -30..30 deg (paper): a 1.2 m
      wooden cabinet front at y = 3.0 or a 4 m glass wall at y = 3.5
      (estimates), the human on the grid x in {-2.4, 2.4}, y in [0.5, 2.5].
    * ``d``: reflector (human, whiteboard, plywood) at (2 m, 0 deg) and the human
      at (2, 2); surface normal turned psi = 0..90 deg in 15 deg steps (estimate
      of the geometry that makes 45 deg the mirror orientation, as the paper says).
    * ``e``: cylinder 1 at (Y, theta) of the paper's three cases with the beam on it,
      cylinder 2 at phi = -80..80 deg every 10 deg (paper) at 2.5 m (estimate).
    """
    opts = _common(overrides)
    setup = opt_choice(overrides, "setup", "a", ("a", "b", "c", "d", "e"))
    step = opt_float(overrides, "grid_step_m", 0.5, lo=0.05, hi=10)
    trials: list[tuple[str, Scene, bool]] = []
    beams = [0.0]
    env: Scene | None = None
    human = PointObject("human", "human", 2.0, 2.0)
    if setup in ("a", "b"):
        kind = opt_choice(overrides, "reflector", "trashcan", FIG14_REFLECTORS)
        if setup == "a":
            for i, x in enumerate(np.round(np.arange(1.22, 6.11, 0.61), 2)):
                trials.append((f"x{i:02d}", Scene((_fig14_reflector(kind, (0.0, float(x))), human)), False))
            trials.append(("human-only", Scene((human,)), False))  # isolates the reflector's paths (Fig. 16(a))
        else:
            pts = [p for p in grid((-2.0, 2.0), (1.0, 3.0), step) if abs(p[0]) >= 1.4 - 1e-9]
            env = Scene((_fig14_reflector(kind, (0.0, 2.5)),))
            trials = _grid_trials(env, pts)
    elif setup == "c":
        kind = opt_choice(overrides, "reflector", "cabinet", ("cabinet", "glass"))
        refl = (board("cabinet", (0.0, 3.0), 1.2, 0.0, "wood", height=1.8, role="reflector") if kind == "cabinet"
                else board("glass", (0.0, 3.5), 4.0, 0.0, "glass", height=2.5, role="reflector"))
        pts = [p for p in grid((-2.4, 2.4), (0.5, 2.5), step) if abs(p[0]) >= 2.4 - 1e-9]
        env = Scene((refl,))
        trials = _grid_trials(env, pts)
        beams = list(np.arange(-30.0, 31.0, 10.0))
    elif setup == "d":
        kind = opt_choice(overrides, "reflector", "whiteboard", ("human", "whiteboard", "plywood"))
        for psi in np.arange(0.0, 91.0, 15.0):
            trials.append((f"psi{int(psi):02d}", Scene((_fig14_reflector(kind, (0.0, 2.0), float(psi)), human)), False))
    else:
        case = opt_int(overrides, "case", 1, lo=0, hi=2)
        y, theta = ((3.5, -10.0), (2.5, 0.0), (1.5, 20.0))[case]
        beams = [theta]
        for phi in np.arange(-80.0, 81.0, 10.0):
            if abs(phi - theta) < 5:
                continue
            c2 = PointObject("c2", "cylinder", *polar(2.5, float(phi)))
            name = f"phi{'m' if phi < 0 else 'p'}{abs(int(phi)):02d}"
            trials.append((name, Scene((PointObject("c1", "cylinder", *polar(y, theta), role="reflector"), c2)), False))
    return _run_trials("hydra-fig14", f"Hydra Fig. 14({setup}) microbenchmark", trials, beams, seed, opts, env=env)


# -- Fig. 17 ------------------------------------------------------------------------------------------------
FIG17_SITES = ((2.0, 0.0), (1.0, 30.0), (2.0, 30.0), (2.0, -15.0), (3.0, -15.0), (2.0, 15.0))
FIG17_SWEEP_SITES = ((2.0, 0.0), (2.0, 30.0), (2.0, -15.0), (2.0, -45.0))


def fig17_human_sites() -> list[tuple[float, float]]:
    """18 positions outside [-60, 60] deg: azimuth +-70, +-90, +-110 deg x range 1.5, 2.5, 3.5 m (estimate)."""
    return [polar(r, s * a) for s in (1, -1) for a in (70.0, 90.0, 110.0) for r in (1.5, 2.5, 3.5)]


@register_scenario(
    "hydra-fig17",
    "1-4 (up to 6) metal cylinders in [-40, 40] deg and a human on 18 positions outside [-60, 60] deg, beam sweeps",
    dict(OPTIONS, reflectors="number of cylinders (1-6, default 4)", layout="count (default) | sweep",
         sweep_deg="half-width of the beam sweep (default 40; the paper's sweeps: 10, 20, 40, 60)",
         beam_step_deg="beam spacing (deg, default 10)", positions="how many of the 18 human positions (default 18)"),
)
def hydra_fig17(seed: int, overrides: dict[str, str]) -> SimulatedExperiment:
    """Hydra Fig. 17: multiple reflectors (``layout=count``) and beam-sweep width (``layout=sweep``).

    ``count``: the first ``reflectors`` of the paper's six sites, sweep
    [-40, 40] deg.  ``sweep``: the paper's four sites (2 m at 0, 30, -15, -45
    deg) and a sweep of +-``sweep_deg``.  One trial per human position.
    """
    opts = _common(overrides)
    layout = opt_choice(overrides, "layout", "count", ("count", "sweep"))
    n_refl = opt_int(overrides, "reflectors", 4, lo=1, hi=6)
    half = opt_float(overrides, "sweep_deg", 40.0, lo=0.0, hi=80.0)
    step = opt_float(overrides, "beam_step_deg", 10.0, lo=0.5, hi=60.0)
    n_pos = opt_int(overrides, "positions", 18, lo=1, hi=18)
    sites = FIG17_SITES[:n_refl] if layout == "count" else FIG17_SWEEP_SITES
    env = Scene(tuple(PointObject(f"c{i + 1}", "cylinder", *polar(r, a), role="reflector") for i, (r, a) in enumerate(sites)))
    beams = list(np.round(np.arange(-half, half + step / 2, step), 6))
    return _run_trials("hydra-fig17", f"Hydra Fig. 17 ({layout}): {len(sites)} reflectors, sweep +-{half:g} deg",
                       _grid_trials(env, fig17_human_sites()[:n_pos]), beams, seed, opts, env=env)


# -- a user's own scene ---------------------------------------------------------------------------------------
def _scene_object(o: SceneObject, where: str) -> PointObject | Polyline:
    """A simulator object from a scene-file entry; unknown kinds and materials raise one line naming ``where``."""
    if o.material is not None and o.material not in MATERIALS:
        raise ValueError(f"{where}.material: {o.material!r} is not a simulator material; valid: {', '.join(sorted(MATERIALS))}")
    if o.kind in EXTENDED_KINDS:
        return Polyline(o.id, o.kind, tuple((float(a), float(b)) for a, b in o.points),
                        o.material or ("concrete" if o.kind == "wall" else "metal"),
                        float(o.height or (2.5 if o.kind == "wall" else 0.6)), o.role, o.closed, float(o.thickness_m))
    if o.kind not in KIND_DEFAULTS:
        raise ValueError(f"{where}.kind: {o.kind!r} is not a simulator kind; valid: "
                         f"{', '.join(sorted(KIND_DEFAULTS) + list(EXTENDED_KINDS))} (use kind: circle with a radius and "
                         f"material for any other compact object)")
    return PointObject(o.id, o.kind, *o.xy(), material=o.material, radius=o.radius, height=o.height, role=o.role)


def hydra_scene_experiment(spec: SceneSpec, seed: int, opts: dict) -> SimulatedExperiment:
    """Simulate a user's scene file (:class:`radarflow.schemas.scene.SceneSpec`) as a beam-swept cascade experiment.

    The cascade stands at the origin facing +y and sweeps ``spec.beams_deg``;
    each trial's scene is the file's ``objects`` plus that trial's own, and
    the room is evaluated once for every trial (as the paper's scenarios).
    ``background: true`` adds the empty room as trial ``bg``.  ``opts`` are
    the ``--set`` options of the built-in Hydra scenarios (frames, chirps,
    snr_db, max_order, facet_m, breathing_mm).
    """
    source = spec.source
    env = Scene(tuple(_scene_object(o, f"{source}: objects[{i}]") for i, o in enumerate(spec.objects)))
    trials = [(name, env + Scene(tuple(_scene_object(o, f"{source}: trials.{name}[{i}]") for i, o in enumerate(objs))), False)
              for name, objs in spec.trials.items()]
    if spec.background:
        trials.append(("bg", env, True))
    desc = spec.description or f"scene file {source}"
    return _run_trials(spec.experiment, desc, trials, [float(b) for b in spec.beams_deg], seed, opts, env=env)


@register_scenario(
    "hydra-scene",
    "your own scene: objects, beams and trials from a scene file (--set scene=FILE.yaml; format in docs/scenes.md)",
    dict(OPTIONS, scene="path of the scene file (YAML; required)"),
    file_options=("scene",),
)
def hydra_scene(seed: int, overrides: dict) -> SimulatedExperiment:
    """``hydra-scene``: :func:`hydra_scene_experiment` on the parsed file that ``radarflow.flows.simulate`` hands over."""
    spec = overrides.get("scene")
    if not isinstance(spec, SceneSpec):
        raise ValueError("scenario 'hydra-scene' needs --set scene=FILE.yaml (a scene file; see docs/scenes.md)")
    return hydra_scene_experiment(spec, seed, _common(overrides))


__all__ = ["BF_TX", "FIG17_SITES", "HYDRA_CHIRP", "MODEL", "beam_weights", "breathing", "cascade_capture", "fig17_human_sites",
           "hydra_scene_experiment", "u_staircase"]
