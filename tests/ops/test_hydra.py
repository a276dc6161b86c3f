from __future__ import annotations

import os
import sys

import numpy as np
import pydantic
import pytest
import xarray as xr

from radarflow.ops.detections import AlgorithmResult, Detection
from radarflow.ops.hydra import HydraParams, beam_pattern, hydra_localize, hydra_metrics, mainlobe
from radarflow.schemas.conventions import global_to_local, local_to_global

sys.path.insert(0, os.path.dirname(__file__))
from hydra_scenes import make_cell, polar  # noqa: E402

H1, H2 = polar(2.5, -15.0), polar(2.5, 30.0)  # Fig. 9: radar beams at H1, H2 outside the beam
C1, C2, C3 = polar(2.5, 0.0), polar(2.0, 50.0), polar(2.0, 150.0)  # Fig. 11: C3 behind the radar


def _local(res, variant):
    pose = np.array([res.maps.attrs["pose_x_m"], res.maps.attrs["pose_y_m"]])
    return [global_to_local(np.array([d.x_m, d.y_m]), pose, res.maps.attrs["yaw_deg"])
            for d in res.detections if d.variant == variant]


def _err(res, variant, target):
    pts = _local(res, variant)
    return min(np.hypot(*(p - target)) for p in pts) if pts else np.inf


@pytest.fixture(scope="module")
def fig9():
    cell = make_cell([H1, H2], [-15.0], noise=1e-3)
    return cell, hydra_localize(cell, HydraParams(max_order=2))


def test_target_outside_the_beam_found_by_double_bounce(fig9):
    _, res = fig9
    assert _err(res, "single-bounce", H1) < 0.1
    assert _err(res, "double-bounce", H2) < 0.3
    assert _err(res, "single-bounce", H2) > 0.3 and _err(res, "baseline", H2) > 0.3
    assert all(d.order == {"single-bounce": 1, "double-bounce": 2, "baseline": 1}[d.variant] for d in res.detections)


def test_target_behind_the_radar_found_by_triple_bounce():
    cell = make_cell([C1, C2, C3], [0.0], noise=1e-3)
    res = hydra_localize(cell, HydraParams())
    assert _err(res, "double-bounce", C2) < 0.3
    assert _err(res, "triple-bounce", C3) < 0.5
    assert min(p[0] for p in _local(res, "triple-bounce")) < 0  # behind the radar
    tcr3 = res.maps["tcr_triple_bounce"]
    assert tcr3.dims == ("range", "azimuth") and res.maps.azimuth_deg.size == 360
    assert res.maps["azimuth_deg"].attrs["units"] == "degree" and res.maps["range_m"].attrs["units"] == "m"
    assert np.isnan(res.maps["tcr_single_bounce"].sel(azimuth=slice(0, 50))).all()  # -180..-131: outside +-90


def test_numpy_and_dask_chunks_give_the_same_result(fig9):
    cell, res = fig9
    lazy = cell.chunk({"frame": 2, "sample": 100})
    res_lazy = hydra_localize(lazy, HydraParams(max_order=2))
    assert [(d.variant, round(d.x_m, 9), round(d.y_m, 9)) for d in res.detections] == [
        (d.variant, round(d.x_m, 9), round(d.y_m, 9)) for d in res_lazy.detections]
    np.testing.assert_allclose(res_lazy.maps["tcr_double_bounce"], res.maps["tcr_double_bounce"], rtol=1e-6)


def test_global_frame_pose_and_orientation():
    cell = make_cell([H1, H2], [-15.0], noise=1e-3, pose_xy=(1.0, 2.0), yaw_deg=10.0, orientation_deg=20.0)
    res = hydra_localize(cell, HydraParams(max_order=1))
    want = local_to_global(H1[None], np.array([1.0, 2.0]), 30.0)[0]
    got = [np.array([d.x_m, d.y_m]) for d in res.detections if d.variant == "single-bounce"]
    assert min(np.hypot(*(g - want)) for g in got) < 0.1
    assert res.maps.attrs["yaw_deg"] == 30.0
    assert {d.variant for d in res.detections} == {"single-bounce", "baseline"}
    assert "tcr_double_bounce" not in res.maps


def test_background_subtraction_for_the_multi_bounce_stages():
    cell = make_cell([H1, H2], [-15.0], noise=1e-3, seed=1)
    empty = make_cell([H1], [-15.0], noise=1e-3, seed=2)
    res = hydra_localize(cell, HydraParams(max_order=2), background=empty)
    assert _err(res, "single-bounce", H1) < 0.1  # stage 1 keeps the raw data: the reflector stays an anchor
    assert _err(res, "double-bounce", H2) < 0.3
    ignored = hydra_localize(cell, HydraParams(max_order=1, use_background=False), background=empty)
    assert _err(ignored, "single-bounce", H1) < 0.1


def test_cap_and_exact_method_agree_with_fast():
    cell = make_cell([H1, H2], [-15.0], noise=1e-3)
    coarse = dict(range_min_m=1.0, range_max_m=4.0, range_step_m=0.1, azimuth_step_deg=2.0, max_order=2)
    fast = hydra_localize(cell, HydraParams(**coarse))
    exact = hydra_localize(cell, HydraParams(**coarse, method="exact"))
    assert [(d.variant, d.x_m, d.y_m) for d in fast.detections] == [(d.variant, d.x_m, d.y_m) for d in exact.detections]
    peak = np.nanmax(exact.maps["power_double_bounce"].values)
    diff = np.nanmax(np.abs(fast.maps["power_double_bounce"].values - exact.maps["power_double_bounce"].values))
    assert diff <= 2e-3 * peak  # power: twice the 1e-3 amplitude agreement
    capped = hydra_localize(cell, HydraParams(**coarse, cap=1, power_floor_db=-20))
    assert sum(d.variant == "double-bounce" for d in capped.detections) <= 1


def test_beam_pattern_and_mainlobe():
    pos = np.stack([np.zeros(9), np.arange(9) * 2 * 3.9e-3], -1)
    lo, hi = mainlobe(np.ones(9), pos, 3.9e-3)
    assert -4 < lo < -3 and 3 < hi < 4  # first nulls at asin(1/18) = 3.2 deg
    g = beam_pattern(np.ones(9), pos, 3.9e-3, np.array([0.0, 30.0]))
    np.testing.assert_allclose(g, [9.0, 9.0], rtol=1e-9)  # 2-lambda spacing: grating lobe at 30 deg


def test_params_are_checked():
    with pytest.raises(pydantic.ValidationError, match="extra"):
        HydraParams(nonsense=1)
    with pytest.raises(pydantic.ValidationError, match="range_max_m=1.0 must exceed range_min_m=2.0"):
        HydraParams(range_min_m=2.0, range_max_m=1.0)
    with pytest.raises(pydantic.ValidationError):
        HydraParams(method="slow")
    cell = make_cell([H1], [-15.0])
    with pytest.raises(ValueError, match=r"tx_configs \[3\] do not exist"):
        hydra_localize(cell, HydraParams(tx_configs=[3], max_order=1))


def test_metrics_rows(fig9):
    _, res = fig9
    truth = [{"id": "h1", "kind": "human", "x": 0.0, "y": 0.0, "role": "reflector"},
             {"id": "h2", "kind": "human", "beyond_fov": True,
              **dict(zip("xy", local_to_global(H2[None], np.zeros(2), 90.0)[0]))}]
    rows = hydra_metrics(res, truth)
    err = {r["variant"]: r["value"] for r in rows if r["metric"] == "localization_error"}
    assert set(err) == {"single-bounce", "double-bounce", "triple-bounce", "baseline"}
    assert err["double-bounce"] < 0.3 < err["single-bounce"] and err["triple-bounce"] == err["double-bounce"]
    rec = {r["variant"]: r["value"] for r in rows if r["metric"] == "recall_0p3"}
    assert rec["double-bounce"] == 1.0 and rec["baseline"] == 0.0
    assert {r["metric"] for r in rows} == {"localization_error", "detections", "precision_0p3", "recall_0p3"}


def test_precision_leaves_out_unscored_objects():
    """Detections of a reflector or wall (SPEC: 'not scored') are neither hits nor false alarms."""
    dets = [Detection("single-bounce", 0.0, 2.5, 9.0, "1", 1),  # the trashcan (reflector)
            Detection("single-bounce", 0.0, 4.0, 8.0, "1", 1),  # on the wall (clutter)
            Detection("double-bounce", 1.9, 1.6, 5.0, "1", 2),  # the human
            Detection("double-bounce", -3.0, 3.0, 4.0, "1", 2)]  # nothing there: a false alarm
    truth = [{"id": "can", "kind": "trashcan", "x": 0.0, "y": 2.5, "role": "reflector"},
             {"id": "wall", "kind": "wall", "points": [[-1.0, 4.0], [1.0, 4.0]], "role": "clutter"},
             {"id": "h", "kind": "human", "x": 2.0, "y": 1.6, "beyond_fov": True}]
    rows = hydra_metrics(AlgorithmResult(dets, xr.Dataset()), truth)
    prec = {r["variant"]: r["value"] for r in rows if r["metric"] == "precision_0p3"}
    assert np.isnan(prec["single-bounce"])  # only unscored objects detected: nothing to score
    assert prec["double-bounce"] == 0.5  # the human and the false alarm count; the trashcan and wall do not
    strict = {r["variant"]: r["value"] for r in hydra_metrics(AlgorithmResult(dets, xr.Dataset()), truth[2:])
              if r["metric"] == "precision_0p3"}
    assert strict["double-bounce"] == 0.25  # without the truth of the reflectors every other detection is false


def test_threshold_scope_beam_or_sweep():
    from radarflow.ops.hydra import _detect, _grid

    grid, cols = _grid(HydraParams())
    rng = np.random.default_rng(0)
    shape = (len(grid.range_m), int(cols.sum()))
    strong, weak = rng.uniform(0.5, 1.0, shape), rng.uniform(0.5, 1.0, shape)
    strong[40, 60] = 400.0  # TCR ~ 500
    weak[80, 120] = 100.0  # TCR ~ 130: above half its own map's maximum, below half the sweep's
    valid = np.ones(shape, bool)
    found = {}
    for scope in ("beam", "sweep"):
        p = HydraParams(cfar_threshold_scope=scope)
        found[scope] = [[(round(d.range_m, 2), d.azimuth_deg) for d in dets]
                        for _, dets in _detect([(strong, valid), (weak, valid)], p, False, grid, cols)]
    az = grid.azimuth_deg[cols]
    assert found["beam"] == [[(round(grid.range_m[40], 2), az[60])], [(round(grid.range_m[80], 2), az[120])]]
    assert found["sweep"] == [found["beam"][0], []]


def test_cells_whose_beat_aliases_are_not_evaluated():
    """max_beat_fraction: a cell whose longest modelled path beats at or above fs folds onto shorter
    paths (complex sampling); such cells are left out of every stage, and only those."""
    from radarflow.ops.hydra import _in_passband
    from radarflow.ops.multibounce import Chirp
    from radarflow.schemas.conventions import C

    chirp = Chirp(77e9, 79e12, 8e6, 5e-6, 256)
    l_max = 8e6 * C / 79e12  # 30.36 m of path
    p, q = np.array([[4.0, 0.0]]), np.array([[2.0, 2.0], [0.0, 3.0]])
    xy = np.array([[[-9.0, 0.0], [-1.0, 0.5], [10.0, 0.0]]])  # longest paths 31.0, 15.6, 23.4 m
    longest = [max(np.hypot(*p[0]) + np.hypot(*(p[0] - x)) + np.hypot(*(x - b)) + np.hypot(*b) for b in q) for x in xy[0]]
    assert (_in_passband(xy, p, q, chirp, 1.0)[0] == (np.array(longest) < l_max)).all()
    assert _in_passband(xy, p, q, chirp, 1.0)[0].tolist() == [False, True, True]
    assert _in_passband(xy, p, q, chirp, None).all()
    zero = np.zeros((1, 2))
    assert _in_passband(np.array([[15.0, 0.0], [15.3, 0.0]]), zero, zero, chirp, 1.0).tolist() == [True, False]

    cell = make_cell([C1, C2, C3], [0.0], noise=1e-3)
    assert _err(hydra_localize(cell, HydraParams()), "triple-bounce", C3) < 0.5
    # this cell's fs (10 MHz) leaves every path of its 8 m grid in band; 0.6 fs (22.8 m) cuts the far cells
    res = hydra_localize(cell, HydraParams(max_beat_fraction=0.6))
    off = hydra_localize(cell, HydraParams(max_beat_fraction=None))
    s1 = np.array(res.extra["local"]["S1"])
    rx = np.concatenate([s1, np.array(res.extra["local"]["S2"]).reshape(-1, 2)])
    rg, az = np.meshgrid(res.maps.range_m.values, np.deg2rad(res.maps.azimuth_deg.values), indexing="ij")
    cells = np.stack([rg * np.cos(az), rg * np.sin(az)], -1)
    fs, s = float(cell["sample_rate_hz"]), float(cell["slope_hz_per_s"])
    aliased = ~_in_passband(cells, s1, rx, Chirp(77e9, s, fs, 0.0, 1), 0.6)
    assert 0 < aliased.mean() < 0.5
    assert np.isnan(res.maps["power_triple_bounce"].values[aliased]).all()
    assert np.isfinite(off.maps["power_triple_bounce"].values[aliased]).any()


def test_leakage_filter_removes_a_lone_objects_own_echo():
    """A single point in the beam has no double-bounce path, yet its strong echo leaks into the double-bounce
    map next to it (range and receive sidelobes); the fitted echo of S1 explains that leakage, and a real
    double-bounce target (Fig. 9's H2) is kept.  By default (leakage_drops="report") the leakage detection is
    not reported but stays in S2, stage 3's anchors; "anchors" drops it from S2 as well."""
    lone = make_cell([C1], [0.0], noise=1e-3)
    off = hydra_localize(lone, HydraParams(max_order=2, leakage_factor=0.0))
    assert len(_local(off, "double-bounce")) >= 1
    on = hydra_localize(lone, HydraParams(max_order=2))
    assert _local(on, "double-bounce") == [] and on.extra["local"]["S2_reported"] == []
    assert np.allclose(on.extra["local"]["S2"], off.extra["local"]["S2"])
    dropped = hydra_localize(lone, HydraParams(max_order=2, leakage_drops="anchors"))
    assert _local(dropped, "double-bounce") == [] and dropped.extra["local"]["S2"] == []
    np.testing.assert_array_equal(on.maps["power_double_bounce"].values, off.maps["power_double_bounce"].values)
    cell = make_cell([H1, H2], [-15.0], noise=1e-3)
    for drops in ("report", "anchors"):
        assert _err(hydra_localize(cell, HydraParams(max_order=2, leakage_drops=drops)), "double-bounce", H2) < 0.3
    assert HydraParams().leakage_factor == 2.0 and HydraParams().leakage_drops == "report"


def test_refine_peak_and_echo_model_of_a_point():
    """Off the 6 cm x 1 deg grid, the refined single-bounce peak lands on the simulated point, and the fitted
    echo model (the double-bounce leakage test's, S1 echoes only) reproduces its matched-filter output there."""
    from radarflow.ops.hydra import HydraParams, _beams, known_paths_basis, known_paths_model, refine_peak
    from radarflow.ops.multibounce import Elements, single_bounce
    from radarflow.ops.range import cell_if_vectors, window_taps

    target = polar(2.53, 3.4)
    cell = make_cell([target], [0.0], noise=1e-4)
    p = HydraParams()
    el = Elements(cell["tx_pos"].transpose("tx", "xy").values, cell["rx_pos"].transpose("rx", "xy").values)
    b = _beams(cell, p, el)[0]
    y, _ = cell_if_vectors(cell, window=p.window)
    start = polar(2.52, 3.0)  # the grid cell a detection would report
    q = refine_peak(y[b.config], b.weights, el, b.chirp, start, 0.06, 1.0)
    assert np.hypot(*(q - target)) < 0.01 < np.hypot(*(start - target))
    # the band-centre norm the triple-bounce leakage filter uses lands on the point as well
    q_centre = refine_peak(y[b.config], b.weights, el, b.chirp, start, 0.06, 1.0, norm="centre")
    assert np.hypot(*(q_centre - target)) < 0.01
    basis = known_paths_basis(q[None], np.empty((0, 2)), el, b.chirp)
    y_model = known_paths_model(y[b.config], b.weights, basis, window_taps(p.window, b.chirp.n_sample))
    got = single_bounce(y_model, b.weights, el, b.chirp, q[None], method="exact")
    want = single_bounce(y[b.config], b.weights, el, b.chirp, q[None], method="exact")
    np.testing.assert_allclose(got, want, rtol=1e-3)  # the fit is in the data domain: noise 1e-4 of the echo


def test_double_bounce_excludes_the_swept_sector():
    """mainlobe_scope: by default the double-bounce stage leaves out the whole swept sector (every cell lit by
    some beam's main lobe); the per-beam reading lets the reflector that one beam lights become a double-bounce
    detection (radar -> R2 -> R1 -> radar) in the map of the other beam."""
    r1, r2, human = polar(2.0, -20.0), polar(2.5, 20.0), polar(2.0, -60.0)
    cell = make_cell([r1, r2, human], [-20.0, 20.0], noise=1e-3)
    out = {scope: hydra_localize(cell, HydraParams(max_order=2, mainlobe_scope=scope)) for scope in ("sweep", "beam")}
    lobes = out["sweep"].extra["mainlobe_deg"]
    lo, hi = min(a for a, _ in lobes), max(b for _, b in lobes)
    assert lo < -20 and hi > 20

    def inside(res):
        return [p for p in _local(res, "double-bounce") if lo <= np.degrees(np.arctan2(p[1], p[0])) <= hi]

    assert inside(out["beam"]) and not inside(out["sweep"])
    for res in out.values():
        assert _err(res, "double-bounce", human) < 0.3
    power = out["sweep"].maps["power_double_bounce"]
    in_sector = (power.azimuth_deg >= lo) & (power.azimuth_deg <= hi)
    assert np.isnan(power.where(in_sector, drop=True)).all()
    assert np.isfinite(out["beam"].maps["power_double_bounce"].where(in_sector, drop=True)).any()


def test_single_bounce_union_keeps_the_object_not_its_receive_sidelobes():
    """single_merge_by: over a beam sweep a cylinder is seen by many beams, and beams that do not light it show
    only its receive-sidelobe repeats (+-11 deg away), with a lower clutter median and so a higher TCR.  Merging
    the union by power keeps the cylinder itself; merging by TCR keeps the repeats."""
    cyl = polar(1.0, 30.0)
    cell = make_cell([cyl], [-40.0, -30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0, 40.0], noise=1e-3, max_order=1)
    s1 = {by: np.array(hydra_localize(cell, HydraParams(max_order=1, single_merge_by=by)).extra["local"]["S1"])
          for by in ("power", "tcr")}
    dist = {by: np.hypot(*(pts - cyl).T) for by, pts in s1.items()}
    assert len(s1["power"]) == 1 and dist["power"][0] < 0.1
    assert dist["tcr"].min() > 0.15  # both repeats, 0.18 m either side, and not the cylinder
    assert HydraParams().single_merge_by == "power"


def test_double_bounce_excludes_the_other_s1_objects_echoes():
    """iso_delay_single_echoes=True: S1 object q's own echo (path 2|q|) also reaches anchor a's double-bounce map, on
    the contour |a| + |a - x| + |x| = 2|q|; those cells are left out like the anchor's own echo.  With every beam
    averaging over both anchors (and double-bounce data), that echo otherwise outranks the human."""
    r1, r2, human = polar(2.0, -20.0), polar(2.5, 20.0), polar(2.0, -60.0)
    cell = make_cell([r1, r2, human], [-20.0, 20.0], noise=1e-3, max_order=2)
    out = {on: hydra_localize(cell, HydraParams(max_order=2, anchor_min_gain_db=-300.0, iso_delay_single_echoes=on))
           for on in (True, False)}
    s1 = np.array(out[True].extra["local"]["S1"])
    assert len(s1) == 2 and np.allclose(s1, out[False].extra["local"]["S1"])
    a, q = (s1[0], s1[1]) if np.hypot(*(s1[0] - r1)) < 0.3 else (s1[1], s1[0])
    power = {on: res.maps["power_double_bounce"] for on, res in out.items()}
    r, az = np.meshgrid(power[True].range_m.values, np.deg2rad(power[True].azimuth_deg.values), indexing="ij")
    x, y = r * np.cos(az), r * np.sin(az)
    band = (np.abs(np.hypot(x - a[0], y - a[1]) + r - (2 * np.hypot(*q) - np.hypot(*a))) < 0.1)
    band &= np.isfinite(power[False].values)  # cells the other rules leave in
    assert band.sum() > 50 and np.isnan(power[True].values[band]).all()
    assert _err(out[True], "double-bounce", human) < 0.3 < _err(out[False], "double-bounce", human)
    assert not HydraParams().iso_delay_single_echoes  # off by default: mixed on the reproduction scenes


def test_triple_leakage_filter_drops_what_the_known_paths_explain():
    """Data with no triple-bounce path at all (Fig. 9's reflector and human, paths up to double bounce): every
    triple-bounce detection is a false alarm, and the human's double-bounce paths are what light the triple map.
    The filter (default on) drops those detections and leaves the double-bounce stage's human where it was."""
    cell = make_cell([H1, H2], [-15.0], max_order=2, noise=1e-3)
    off = hydra_localize(cell, HydraParams(triple_leakage_factor=0.0))
    on = hydra_localize(cell, HydraParams())
    assert len(_local(off, "triple-bounce")) >= 2
    assert len(_local(on, "triple-bounce")) < len(_local(off, "triple-bounce"))
    assert _err(on, "double-bounce", H2) == _err(off, "double-bounce", H2) < 0.3
    np.testing.assert_array_equal(on.maps["tcr_triple_bounce"], off.maps["tcr_triple_bounce"])  # maps unchanged


def test_known_paths_basis_is_the_spec_model_of_the_known_paths():
    """The running-product evaluation equals SPEC section 1's model of the exact per-element path lengths, and
    the least-squares fit reproduces data made of those paths."""
    from radarflow.ops.hydra import known_paths_basis, known_paths_model
    from radarflow.ops.multibounce import Chirp, Elements, path_lengths
    from radarflow.schemas.conventions import fmcw_model

    rng = np.random.default_rng(0)
    el = Elements(rng.normal(0, 0.02, (12, 2)), rng.normal(0, 0.02, (16, 2)))
    chirp = Chirp(77e9, 30e12, 10e6, 5e-6, 256)
    q1, s2 = np.array([[2.0, 0.3], [3.0, -1.0]]), np.array([[1.0, 2.0]])
    got = known_paths_basis(q1, s2, el, chirp)
    lengths = np.concatenate([path_lengths(q1, el)] + [path_lengths(s2, el, **{k: a}) for a in q1
                                                        for k in ("tx_anchor", "rx_anchor")])
    want = fmcw_model(lengths, chirp.sample_times(), chirp.start_freq_hz, chirp.slope_hz_per_s)
    assert got.shape == (6, 12, 16, 256)
    np.testing.assert_allclose(got, want, atol=1e-10)
    w, taps = np.exp(1j * rng.uniform(0, 6, 12)), np.hanning(256)
    y = np.einsum("t,ktrn->rn", w, want * np.array([1.0, 0.5j, 0.2, 0.1, -0.3, 0.05])[:, None, None, None]) * taps
    np.testing.assert_allclose(known_paths_model(y, w, got, taps), y, atol=1e-9 * np.abs(y).max())
    # a path outside the basis (a point echo 4.3 m away) is mostly left out of the fit: an identity "fit" would
    # give a misfit equal to it
    extra = np.einsum("t,ktrn->rn", w, fmcw_model(path_lengths(np.array([[4.0, 1.5]]), el), chirp.sample_times(),
                                                   chirp.start_freq_hz, chirp.slope_hz_per_s)) * taps
    assert np.abs(known_paths_model(y + extra, w, got, taps) - y).max() < 0.1 * np.abs(extra).max()
    # sample counts that are no perfect square take the two-level running product's remainder block
    for n in (200, 17, 1):
        short = Chirp(77e9, 30e12, 10e6, 5e-6, n)
        np.testing.assert_allclose(known_paths_basis(q1, s2, el, short),
                                   fmcw_model(lengths, short.sample_times(), short.start_freq_hz,
                                              short.slope_hz_per_s), atol=1e-10)


def test_tdm_configurations_are_combined_coherently_as_a_virtual_array():
    """TDM MIMO (the cascade's TX4..TX12 in turn): by default (``tx_combine="auto"``) the nine configurations
    are one beam whose eq. 4 map is |sum_c sigma_c|^2, the SPEC sum over every (configuration, rx, sample);
    ``"beams"`` images each on its own.  Two points 2.5 m out, 3 deg apart: the virtual array resolves them
    into exactly two S1 objects, each within 0.1 m; one configuration alone (16 sparse receivers) does not, and
    the union of the nine configurations imaged apart holds their grating lobes as well."""
    from radarflow.ops.hydra import _beams
    from radarflow.ops.multibounce import Elements, single_bounce
    from radarflow.ops.range import cell_if_vectors

    a, b = polar(2.5, 10.0), polar(2.5, 13.0)
    cell = make_cell([a, b], [], tdm=True, max_order=1, noise=1e-5)
    coarse = dict(range_min_m=2.0, range_max_m=3.0, range_step_m=0.06, azimuth_step_deg=1.0, max_order=1,
                  merge_radius_m=0.05)
    el = Elements(cell["tx_pos"].transpose("tx", "xy").values, cell["rx_pos"].transpose("rx", "xy").values)
    (beam,) = _beams(cell, HydraParams(**coarse), el)
    assert beam.configs == tuple(range(9)) and beam.mainlobe_deg == (np.inf, -np.inf)
    assert len(_beams(cell, HydraParams(**coarse, tx_combine="beams"), el)) == 9
    coh = hydra_localize(cell, HydraParams(**coarse, method="exact", window="none"))
    y, _ = cell_if_vectors(cell, window="none")
    w = cell["tx_weights"].transpose("tx_config", "tx").values
    power = coh.maps["power_single_bounce"]
    for r_m, az in ((2.5, 10.0), (2.44, 13.0), (2.8, 40.0)):
        i, j = np.argmin(np.abs(power.range_m.values - r_m)), np.argmin(np.abs(power.azimuth_deg.values - az))
        p = polar(float(power.range_m[i]), float(power.azimuth_deg[j]))[None]
        want = abs(sum(single_bounce(y[c], w[c], el, beam.chirp, p, method="exact")[0] for c in range(9))) ** 2
        np.testing.assert_allclose(float(power[i, j]), want, rtol=1e-5)  # the map is float32
    assert len(_local(coh, "single-bounce")) == 2 and max(_err(coh, "single-bounce", t) for t in (a, b)) < 0.1
    one = hydra_localize(cell, HydraParams(**coarse, tx_configs=[4]))
    assert max(_err(one, "single-bounce", t) for t in (a, b)) > 0.1
    apart = hydra_localize(cell, HydraParams(**coarse, tx_combine="beams"))  # the union adds their grating lobes
    assert len(_local(apart, "single-bounce")) > 2
