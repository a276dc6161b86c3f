"""The MPL algorithm (TTW paper eqs. 4-7), its fast/exact twins and the entry point on simulated data."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radarflow.ops.metrics import chamfer, precision_recall
from radarflow.ops.mpl import (
    MplParams,
    combine_subsets,
    default_min_subset,
    explain_away,
    explain_cover,
    extract_people,
    mpl_localize,
    peak_set,
    radial_tables,
    range_union,
    ring_cover_matrix,
    ring_intensity_at,
    ring_map_exact,
    ring_maps,
    sigma_superposition_map,
    wall_range,
)
from radarflow.ops.scenarios_ttw import build_ttw, simulated_dataset, truth_xy
from radarflow.ops.uwb_sim import Wall, slab_path


@pytest.fixture(scope="module")
def los5():
    exp = build_ttw(0, {"positions": "5", "people": "3", "duration_s": "12"}, wall=False)
    return exp, simulated_dataset(exp)


@pytest.fixture(scope="module")
def wall5():
    exp = build_ttw(0, {"positions": "5", "people": "3", "duration_s": "12"}, wall=True)
    return exp, simulated_dataset(exp)


def _xy(res, variant="mpl"):
    return np.array([[d.x_m, d.y_m] for d in res.by_variant(variant)]).reshape(-1, 2)


# ------------------------------------------------------------------- eqs. 4-5


def test_peak_set_golden():
    s = np.array([0.0, 3, 1, 1, 5, 2, 0, 0, 4])
    assert peak_set(s, window=1).tolist() == [1, 4, 8]
    assert peak_set(s, window=3).tolist() == [4, 8]
    assert peak_set(s, window=1, min_ratio=4.0).tolist() == [4, 8]  # median 1 -> sigma >= 4
    assert peak_set(np.array([1.0, np.nan, 0.5, 0.7]), window=1).tolist() == [0, 3]  # NaN bins are skipped


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0, 10, allow_nan=False), min_size=3, max_size=40), st.integers(1, 5))
def test_peak_set_matches_definition(values, w):
    s = np.array(values)
    want = [d for d in range(len(s)) if s[d] > 0 and all(s[d] >= s[l] for l in range(max(d - w, 0), min(d + w, len(s) - 1) + 1))]
    assert peak_set(s, window=w).tolist() == want


def test_peak_set_errors():
    with pytest.raises(ValueError, match=r"sigma has shape \(2, 2\)"):
        peak_set(np.zeros((2, 2)), window=1)
    with pytest.raises(ValueError, match="window=0 must be >= 1"):
        peak_set(np.zeros(4), window=0)


def test_range_union():
    assert range_union([np.array([2.0, 1.0]), np.array([2.0, 3.5]), np.array([])]).tolist() == [1.0, 2.0, 3.5]
    assert range_union([]).size == 0


# ------------------------------------------------------------------- eqs. 6-7


def test_combine_subsets_is_the_sum_of_products():
    rng = np.random.default_rng(0)
    maps = rng.uniform(0, 2, (5, 3, 4))
    want = np.zeros((3, 4))
    for k in (3, 4, 5):
        for sub in itertools.combinations(range(5), k):
            want += np.prod(maps[list(sub)], axis=0)
    np.testing.assert_allclose(combine_subsets(maps, min_subset=3), want)
    with pytest.raises(ValueError, match="min_subset \\(n_p\\) = 6; valid: 1..5"):
        combine_subsets(maps, min_subset=6)


def test_default_min_subset():
    assert [default_min_subset(p) for p in (1, 2, 3, 5)] == [1, 2, 3, 4]


def test_ring_map_exact_is_eq6():
    x = np.array([0.0, 1.0, 2.0])
    m = ring_map_exact(x, np.array([0.0]), np.zeros(2), np.array([1.0, 2.0]), sigma=0.5)
    def g(rho):
        return sum(np.exp(-((rho - r) ** 2) / 0.5) / np.sqrt(2 * np.pi * 0.25) for r in (1.0, 2.0))
    np.testing.assert_allclose(m[0], g(x))


@pytest.mark.parametrize("n_p", [1, 2, 3])
@pytest.mark.parametrize("beam", [False, True])
def test_fast_rings_match_exact(n_p, beam):
    rng = np.random.default_rng(n_p)
    x = np.arange(-2.0, 2.0, 0.013)
    y = np.arange(0.0, 4.0, 0.017)
    centres = np.array([[-1.0, 0.0], [0.0, 0.1], [1.0, 0.0]])
    rings = [rng.uniform(1.0, 4.0, 6) for _ in centres]
    yaws = [rng.uniform(0, 2 * np.pi, 6) for _ in centres] if beam else None
    fast, _ = ring_maps(x, y, centres, rings, sigma=0.05, min_subset=n_p, ring_yaw_rad=yaws)
    exact, _ = ring_maps(x, y, centres, rings, sigma=0.05, min_subset=n_p, ring_yaw_rad=yaws, method="exact")
    assert exact.max() > 0
    assert np.abs(fast - exact).max() < 1e-3 * exact.max()


def test_per_position_maps_and_tables():
    x = np.linspace(-1, 1, 41)
    centres = np.array([[0.0, 0.0], [0.5, 0.0]])
    rings = [np.array([0.7]), np.array([0.4, 0.9])]
    s, per = ring_maps(x, x, centres, rings, min_subset=1, per_position=True)
    _, per_exact = ring_maps(x, x, centres, rings, min_subset=1, per_position=True, method="exact")
    np.testing.assert_allclose(per, per_exact, atol=1e-4 * per_exact.max())
    np.testing.assert_allclose(s, combine_subsets(per_exact, min_subset=1), atol=1e-3 * s.max())
    tab, step = radial_tables(rings, sigma=0.05)
    assert tab.shape[0] == 2 and tab[0, int(round(0.7 / step))] == pytest.approx(1 / np.sqrt(2 * np.pi * 0.05**2))


def test_ring_maps_errors():
    x = np.zeros(3)
    with pytest.raises(ValueError, match="got 1 ring sets for 2 positions"):
        ring_maps(x, x, np.zeros((2, 2)), [np.ones(1)])
    with pytest.raises(ValueError, match=r"centres has shape \(2,\)"):
        ring_maps(x, x, np.zeros(2), [np.ones(1)])
    with pytest.raises(ValueError, match="method='slow'"):
        ring_maps(x, x, np.zeros((1, 2)), [np.ones(1)], min_subset=1, method="slow")


def test_sigma_superposition_fast_matches_exact():
    rng = np.random.default_rng(3)
    x = np.arange(-3, 3, 0.05)
    y = np.arange(0, 6, 0.05)
    r = 0.18 + np.arange(120) * 0.0514
    centres = np.repeat(np.array([[-1.0, 0.0], [1.0, 0.0]]), 3, axis=0)
    sig = [rng.uniform(0, 1, 120) for _ in centres]
    a = sigma_superposition_map(x, y, centres, [r] * 6, sig)
    b = sigma_superposition_map(x, y, centres, [r] * 6, sig, method="exact")
    np.testing.assert_allclose(a, b, atol=1e-9)


# ------------------------------------------------------------------- extraction


def test_extract_people_splits_close_blobs():
    x = np.arange(0, 3, 0.01)
    y = np.arange(0, 2, 0.01)
    gx, gy = np.meshgrid(x, y)
    m = sum(a * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / (2 * 0.06**2))
            for a, cx, cy in [(1.0, 1.0, 1.0), (0.8, 1.25, 1.0), (0.5, 2.5, 0.5)])
    xy, score, tau = extract_people(m, x, y, percentile=95, mode="peaks", min_separation_m=0.15)
    assert len(xy) == 3 and score[0] == pytest.approx(1.0, rel=1e-3)
    np.testing.assert_allclose(xy, [[1.0, 1.0], [1.25, 1.0], [2.5, 0.5]], atol=0.01)
    xy_r, _, _ = extract_people(m, x, y, percentile=95, mode="regions")
    assert len(xy_r) == 2  # the two close blobs form one region above tau: one weighted centroid
    assert 1.0 < xy_r[0, 0] < 1.25
    assert tau == pytest.approx(np.percentile(m, 95))
    with pytest.raises(ValueError, match=r"intensity has shape \(200, 300\); expected"):
        extract_people(m, y, x)
    with pytest.raises(ValueError, match="mode='blobs'"):
        extract_people(m, x, y, mode="blobs")


# ------------------------------------------------------------------- explain-away of ring-crossing ghosts

RADARS3 = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
GX, GY = np.arange(-2.5, 2.5, 0.02), np.arange(0.0, 6.0, 0.02)


def _candidates(rings):
    m, _ = ring_maps(GX, GY, RADARS3, rings, sigma=0.05, min_subset=3, method="exact")
    return extract_people(m, GX, GY, percentile=99, mode="peaks", min_separation_m=0.3)


def test_ring_intensity_at_is_eqs_6_and_7():
    rng = np.random.default_rng(3)
    rings = [rng.uniform(2.0, 4.0, k) for k in (2, 3, 1)]
    m, _ = ring_maps(GX[::10], GY[::10], RADARS3, rings, sigma=0.05, min_subset=2, method="exact")
    gx, gy = np.meshgrid(GX[::10], GY[::10])
    at = ring_intensity_at(np.stack([gx.ravel(), gy.ravel()], 1), RADARS3, rings, sigma=0.05, min_subset=2)
    np.testing.assert_allclose(at.reshape(m.shape), m, rtol=1e-9, atol=1e-12)
    half = [np.full(len(r), 0.5) for r in rings]  # every I_p halved: each product of k maps scales by 2^-k
    at3 = ring_intensity_at(np.array([[0.3, 3.0]]), RADARS3, rings, sigma=0.05, min_subset=3, weights=half)
    assert at3[0] == pytest.approx(ring_intensity_at(np.array([[0.3, 3.0]]), RADARS3, rings, sigma=0.05,
                                                     min_subset=3)[0] / 8)


def test_explain_away_removes_ring_crossing_ghosts():
    """Seated people with exact rings: eq. 7 also peaks where rings of different people cross (above tau_I);
    once the people are accepted those rings are explained and the crossings fall under tau_I."""
    people = np.array([[-0.82, 3.55], [-0.81, 2.52], [-0.27, 3.07]])
    rings = [np.hypot(*(people - c).T) for c in RADARS3]
    xy, score, tau = _candidates(rings)
    assert len(xy) == 5  # three people and two ghosts, e.g. near (0.74, 3.06)
    keep = explain_away(xy, score, tau, RADARS3, rings, sigma=0.05, min_subset=3, gain=0.5, capture_m=0.1)
    assert chamfer(people, xy[keep]) < 0.02 and len(keep) == 3
    assert explain_away(xy, score, tau, RADARS3, rings, sigma=0.05, min_subset=3, gain=0.0).tolist() == [0, 1, 2, 3, 4]


def test_explain_away_keeps_a_person_whose_ring_is_shared():
    """Two people at the same range from the middle radar give it one ring: gain 0.5 keeps both, removing
    the rings outright (gain 1) loses the second one."""
    a, b = np.array([0.0, 2.5]), np.array([0.8, np.sqrt(2.5**2 - 0.8**2)])
    people = np.array([a, b, [-0.6, 3.4]])
    rings = [np.hypot(*(people - c).T) for c in RADARS3]
    rings[1] = np.unique(np.round(rings[1], 9))
    assert len(rings[1]) == 2
    xy, score, tau = _candidates(rings)
    half = explain_away(xy, score, tau, RADARS3, rings, sigma=0.05, min_subset=3, gain=0.5, capture_m=0.1)
    assert chamfer(people, xy[half]) < 0.02 and len(half) == 3
    assert len(explain_away(xy, score, tau, RADARS3, rings, sigma=0.05, min_subset=3, gain=1.0, capture_m=0.1)) == 2


@pytest.mark.parametrize("how", [{"explain": "greedy"}, {"explain": "cover"}])
def test_explain_in_mpl_localize_only_drops_estimates(los5, how):
    exp, ds = los5
    trial = ds.sel(trial="t000").isel(pose=slice(0, 3))
    on = mpl_localize(trial, MplParams(**how))
    off = mpl_localize(trial, MplParams(explain="none"))
    kept = {(round(d.x_m, 9), round(d.y_m, 9)) for d in on.by_variant("mpl")}
    assert kept <= {(round(d.x_m, 9), round(d.y_m, 9)) for d in off.by_variant("mpl")}
    if how["explain"] == "greedy":
        assert on.by_variant("mpl")[0] == off.by_variant("mpl")[0]  # the strongest estimate is always kept
    assert _xy(on, "sigma-superposition").tolist() == _xy(off, "sigma-superposition").tolist()
    assert MplParams().explain == "cover"


def test_relative_intensity_gate_drops_only_faint_estimates(los5):
    exp, ds = los5
    trial = ds.sel(trial="t000").isel(pose=slice(0, 3))
    off = mpl_localize(trial, MplParams(explain="none", min_score_rel=0.0))
    scores = np.array([d.score for d in off.by_variant("mpl")])
    rel = float(np.sort(scores)[len(scores) // 2] / scores.max()) * 1.0001  # drops the weaker half or so
    gated = mpl_localize(trial, MplParams(explain="none", min_score_rel=rel))
    want = [(d.x_m, d.y_m) for d in off.by_variant("mpl") if d.score >= rel * scores.max()]
    assert [(d.x_m, d.y_m) for d in gated.by_variant("mpl")] == want and 0 < len(want) < len(scores)
    assert _xy(gated, "sigma-superposition").tolist() == _xy(off, "sigma-superposition").tolist()
    assert MplParams().min_score_rel == 0.02


def test_ring_cover_matrix_is_the_capture_rule():
    rng = np.random.default_rng(5)
    rings = [rng.uniform(1.5, 4.0, k) for k in (3, 0, 2)]
    pts = rng.uniform([-1.5, 1.0], [1.5, 4.0], (20, 2))
    m = ring_cover_matrix(pts, RADARS3, rings, capture_m=0.1)
    want = [[abs(np.hypot(*(x - RADARS3[p])) - r) <= 0.1 for p in range(3) for r in rings[p]] for x in pts]
    assert m.shape == (20, 5) and m.tolist() == want


def test_explain_cover_fast_equals_exact_and_is_a_smallest_cover():
    rng = np.random.default_rng(11)
    for _ in range(40):
        people = rng.uniform([-1.2, 2.0], [1.2, 3.8], (rng.integers(2, 6), 2))
        rings = [np.hypot(*(people - c).T) + rng.normal(0, 0.02, len(people)) for c in RADARS3]
        cand = np.vstack([people, rng.uniform([-1.2, 2.0], [1.2, 3.8], (rng.integers(0, 6), 2))])
        score = rng.uniform(1, 10, len(cand))
        fast = explain_cover(cand, score, RADARS3, rings, capture_m=0.08)
        exact = explain_cover(cand, score, RADARS3, rings, capture_m=0.08, method="exact")
        assert fast.tolist() == exact.tolist()
        m = ring_cover_matrix(cand, RADARS3, rings, capture_m=0.08)
        assert (m[fast].any(0) == m.any(0)).all()  # every explainable ring is explained
        for k in range(len(fast)):  # and no smaller set does it
            assert not any((m[list(s)].any(0) == m.any(0)).all() for s in itertools.combinations(range(len(cand)), k))


def test_explain_cover_drops_ghosts_and_keeps_a_person_whose_ring_is_shared():
    people = np.array([[-0.82, 3.55], [-0.81, 2.52], [-0.27, 3.07]])
    rings = [np.hypot(*(people - c).T) for c in RADARS3]
    xy, score, tau = _candidates(rings)
    assert len(xy) == 5
    keep = explain_cover(xy, score, RADARS3, rings, capture_m=0.1)
    assert chamfer(people, xy[keep]) < 0.02 and len(keep) == 3
    a, b = np.array([0.0, 2.5]), np.array([0.8, np.sqrt(2.5**2 - 0.8**2)])
    people = np.array([a, b, [-0.6, 3.4]])
    rings = [np.hypot(*(people - c).T) for c in RADARS3]
    rings[1] = np.unique(np.round(rings[1], 9))
    xy, score, tau = _candidates(rings)
    keep = explain_cover(xy, score, RADARS3, rings, capture_m=0.1)
    assert chamfer(people, xy[keep]) < 0.02 and len(keep) == 3


def test_explain_cover_beyond_the_search_limit_completes_greedily():
    """18 people on a line, each with their own rings: the 12 strongest are searched, the other six each explain
    rings nobody else does and are added; an exact duplicate of a kept estimate is not."""
    people = np.stack([np.linspace(-1.5, 1.5, 18), np.full(18, 3.0) + 0.2 * np.arange(18)], 1)
    rings = [np.hypot(*(people - c).T) for c in RADARS3]
    cand = np.vstack([people, people[:1]])
    score = np.concatenate([np.arange(18, 0, -1.0), [0.5]])
    keep = explain_cover(cand, score, RADARS3, rings, capture_m=0.01)
    assert sorted(keep.tolist()) == list(range(18))


# ------------------------------------------------------------------- entry point, simulated physics


def test_mpl_finds_seated_people_los(los5):
    exp, ds = los5
    res = mpl_localize(ds.sel(trial="t000"), MplParams())
    truth = truth_xy(exp, "t000")
    assert chamfer(truth, _xy(res)) < 0.1
    base = _xy(res, "sigma-superposition")
    assert len(base) > 0
    assert chamfer(truth, _xy(res)) < chamfer(truth, base)
    m = res.maps
    assert m["mpl"].dims == ("y", "x") and m["sigma-superposition"].dims == ("y", "x")
    for v in ("mpl", "sigma-superposition"):
        assert m[v].attrs["units"] and m[v].attrs["long_name"] and m[v].attrs["tau"] > 0
    assert m.x.attrs["units"] == "m" and m.sizes["position"] == 5
    assert {d.variant for d in res.detections} == {"mpl", "sigma-superposition"}
    assert all(d.score_unit == "intensity" and d.order is None for d in res.detections)


def test_mpl_through_wall_pushes_estimates_away(wall5, los5):
    """A 25 cm wall delays every echo (~18 cm one way), so estimates move away from the radars."""
    exp, ds = wall5
    res = mpl_localize(ds.sel(trial="t000"), MplParams())
    truth = truth_xy(exp, "t000")
    det = _xy(res)
    assert chamfer(truth, det) < 0.35
    nearest = det[np.argmin(np.linalg.norm(det[:, None] - truth[None], axis=-1), axis=0)]
    assert 0.05 < float(np.mean(nearest[:, 1] - truth[:, 1])) < 0.4
    rng = res.extra["ranges_m"]["x4/2"]
    los_rng = mpl_localize(los5[1].sel(trial="t000"), MplParams()).extra["ranges_m"]["x4/2"]
    shift = np.min(np.abs(np.subtract.outer(rng, los_rng)), axis=1)
    assert len(rng) == len(los_rng) and 0.1 < np.max(np.array(rng) - np.array(los_rng)) < 0.3
    assert shift.max() < 0.3


@pytest.mark.parametrize("eps_r", [3.0, 4.5])
def test_wall_range_matches_the_snell_ray(eps_r):
    """The first-order electrical range behind a known slab is within 0.6 cm of the simulator's exact Snell ray."""
    pts = np.array([[x, y] for x in np.linspace(-3, 3, 13) for y in np.linspace(1.6, 6, 12)])
    for radar in (np.zeros(2), np.array([-2.0, 0.0])):
        exact = slab_path(radar, pts, Wall(offset_m=1.2, thickness_m=0.25, eps_r=eps_r))["electrical_m"]
        approx = wall_range(pts[:, 0] - radar[0], pts[:, 1] - radar[1], radar, (0.0, 1.0, 1.2, 0.25, np.sqrt(eps_r)))
        assert np.abs(approx - exact).max() < 0.006
    # in front of the wall (and inside it) nothing changes
    near = np.array([[0.3, 1.0], [0.0, 1.3]])
    np.testing.assert_allclose(wall_range(near[:, 0], near[:, 1], np.zeros(2), (0.0, 1.0, 1.2, 0.25, 1.7)),
                               np.linalg.norm(near, axis=1))


@pytest.mark.parametrize("beam", [False, True])
def test_fast_rings_with_a_wall_match_exact(beam):
    rng = np.random.default_rng(7)
    x = np.arange(-2.0, 2.0, 0.013)
    y = np.arange(0.0, 4.0, 0.017)
    centres = np.array([[-1.0, 0.0], [0.0, 0.1], [1.0, 0.0]])
    rings = [rng.uniform(1.0, 4.0, 6) for _ in centres]
    yaws = [rng.uniform(0, 2 * np.pi, 6) for _ in centres] if beam else None
    wall = (0.0, 1.0, 1.2, 0.25, np.sqrt(3.0))
    fast, _ = ring_maps(x, y, centres, rings, sigma=0.05, min_subset=2, ring_yaw_rad=yaws, wall=wall)
    exact, _ = ring_maps(x, y, centres, rings, sigma=0.05, min_subset=2, ring_yaw_rad=yaws, wall=wall, method="exact")
    plain, _ = ring_maps(x, y, centres, rings, sigma=0.05, min_subset=2, ring_yaw_rad=yaws)
    assert np.abs(fast - exact).max() < 1e-3 * exact.max()
    assert np.abs(fast - plain).max() > 0.1 * plain.max()  # the wall moves the rings
    sig = [rng.uniform(0, 1, 20) for _ in centres]
    r = [np.linspace(0.5, 4.0, 20)] * 3
    a = sigma_superposition_map(x, y, centres, r, sig, wall=wall)
    b = sigma_superposition_map(x, y, centres, r, sig, wall=wall, method="exact")
    np.testing.assert_allclose(a, b, atol=1e-9 * b.max())


def test_known_wall_removes_the_through_wall_delay(wall5):
    """With the wall's position, thickness and permittivity known, estimates are no longer pushed away."""
    exp, ds = wall5
    truth = truth_xy(exp, "t000")
    plain = _xy(mpl_localize(ds.sel(trial="t000"), MplParams()))
    comp = _xy(mpl_localize(ds.sel(trial="t000"), MplParams(wall_distance_m=1.2)))
    nearest = comp[np.argmin(np.linalg.norm(comp[:, None] - truth[None], axis=-1), axis=0)]
    assert abs(float(np.mean(nearest[:, 1] - truth[:, 1]))) < 0.05
    assert chamfer(truth, comp) < 0.5 * chamfer(truth, plain)


def test_fast_and_exact_give_the_same_people(los5):
    trial = los5[1].sel(trial="t000")
    p = dict(extent_m=(-2.0, 2.0, 1.5, 4.5), resolution_m=0.03)
    a = mpl_localize(trial, MplParams(**p))
    b = mpl_localize(trial, MplParams(**p, method="exact"))
    np.testing.assert_allclose(a.maps["mpl"], b.maps["mpl"], rtol=0, atol=1e-3 * float(b.maps["mpl"].max()))
    np.testing.assert_allclose(_xy(a), _xy(b), atol=0.031)


def test_numpy_and_dask_inputs_agree(los5):
    trial = los5[1].sel(trial="t000")
    p = MplParams(extent_m=(-2.0, 2.0, 1.5, 4.5), resolution_m=0.03)
    a = mpl_localize(trial, p)
    lazy = trial.chunk({"pose": 2, "slow_time": 50, "range_bin": 70})
    assert lazy.iq.chunks is not None
    b = mpl_localize(lazy, p)
    assert a.detections == b.detections
    np.testing.assert_array_equal(a.maps["mpl"].values, b.maps["mpl"].values)


def test_only_captured_cells_are_used(los5):
    trial = los5[1].sel(trial="t000").copy(deep=True)
    trial["captured"][0, 4] = False
    trial["iq"][0, 4] = np.nan
    res = mpl_localize(trial, MplParams())
    assert set(res.extra["ranges_m"]) == {"x4/0", "x4/1", "x4/2", "x4/3"}
    assert res.maps.sizes["position"] == 4


def test_background_equal_to_the_trial_leaves_nothing(los5):
    trial = los5[1].sel(trial="t000")
    res = mpl_localize(trial, MplParams(), background=trial)
    assert res.by_variant("mpl") == []
    assert all(len(r) == 0 for r in res.extra["ranges_m"].values())


def test_rotation_and_beam_weighted_variant():
    exp = build_ttw(3, {"positions": "3", "rotation": "true", "people": "3", "duration_s": "6"}, wall=False)
    trial = simulated_dataset(exp).sel(trial="t000")
    assert trial.sizes["orientation"] == 12
    res = mpl_localize(trial, MplParams(beam_weighted=True))
    truth = truth_xy(exp, "t000")
    assert {d.variant for d in res.detections} == {"mpl", "sigma-superposition", "mpl-beam"}
    for variant, min_recall in (("mpl", 1.0), ("mpl-beam", 0.6)):
        assert chamfer(truth, _xy(res, variant)) < 0.4
        assert precision_recall(list(truth), _xy(res, variant), radius_m=0.3)[1] >= min_recall
    assert res.maps["mpl-beam"].dims == ("y", "x")


def test_params_and_input_errors(los5):
    trial = los5[1].sel(trial="t000")
    with pytest.raises(ValueError, match="sigma_ii"):
        MplParams(sigma_ii=0.1)
    with pytest.raises(ValueError, match="method"):
        MplParams(method="slow")
    with pytest.raises(ValueError, match="min_subset \\(n_p\\) = 6 but the trial has 5 captured radar positions"):
        mpl_localize(trial, MplParams(min_subset=6))
    with pytest.raises(ValueError, match="still has a 'trial' dim"):
        mpl_localize(los5[1], MplParams())
    with pytest.raises(ValueError, match=r"lacks variable\(s\) \['fps_hz'\]"):
        mpl_localize(trial.drop_vars("fps_hz"), MplParams())
    with pytest.raises(ValueError, match="extent_m=\\(1.0, 0.0, 0.0, 1.0\\)"):
        mpl_localize(trial, MplParams(extent_m=(1.0, 0.0, 0.0, 1.0)))
    none = trial.copy(deep=True)
    none["captured"][:] = False
    with pytest.raises(ValueError, match="no captured cell"):
        mpl_localize(none, MplParams())


def test_docstring_examples():
    import doctest

    import radarflow.ops.mpl as mod

    res = doctest.testmod(mod)
    assert res.attempted > 5 and res.failed == 0
