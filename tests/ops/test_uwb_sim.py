"""X4 forward model and the TTW scenarios: physics checks against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from radarflow.ops.scenarios import SCENARIOS, load_all
from radarflow.ops.scenarios_ttw import build_ttw, radar_positions, simulated_dataset, truth_xy
from radarflow.ops.uwb_sim import (
    Person,
    Reflector,
    Scene,
    Wall,
    X4Config,
    antenna_amplitude,
    baseband_frames,
    multipath_echo,
    noise_sigma,
    rf_chain_frames,
    simulate_capture,
    slab_path,
)
from radarflow.schemas.conventions import C
from radarflow.schemas.datasets import validate
from radarflow.schemas.manifest import parse_manifest

CFG = X4Config()
QUIET = 200.0  # snr_db: noise far below float64 round-off of the echoes


def _peak(frame: np.ndarray, near_m: float | None = None, cfg: X4Config = CFG) -> tuple[float, float]:
    """(range, amplitude) of the envelope maximum (within 0.5 m of ``near_m``), from a parabola
    through log|y| (exact for the Gaussian envelope)."""
    a = np.log(np.abs(frame))
    if near_m is not None:
        far = np.abs(cfg.bin_ranges_m() - near_m) > 0.5
        a = np.where(far, -np.inf, a)
    k = int(np.argmax(a))
    den = a[k - 1] - 2 * a[k] + a[k + 1]
    d = (a[k - 1] - a[k + 1]) / (2 * den)
    return cfg.range_offset_m + (k + d) * cfg.bin_length_m, float(np.exp(a[k] - den * d**2 / 2))


def _peak_range(frame: np.ndarray, near_m: float | None = None) -> float:
    return _peak(frame, near_m)[0]


def test_x4_constants():
    # raw-formats 3.5 quotes 8 * 1.5e8 / 23.328e9 = 0.05144 m (c rounded to 3e8); exact c gives 0.05140 m
    assert CFG.bin_length_m == pytest.approx(8 * C / 2 / 23.328e9, rel=1e-12)
    assert CFG.bin_length_m == pytest.approx(8 * 1.5e8 / 23.328e9, rel=1e-3)
    # -10 dB power bandwidth of the Gaussian pulse is 1.5 GHz
    f = 0.75e9
    assert np.exp(-((2 * np.pi * f * CFG.sigma_t_s) ** 2)) == pytest.approx(0.1, rel=1e-9)
    assert CFG.n_bins * CFG.bin_length_m == pytest.approx(9.67, abs=0.01)


def test_antenna_beamwidth_is_65_deg():
    g = antenna_amplitude(np.deg2rad([0.0, 32.5, -32.5, 180.0]), CFG)
    assert g[0] == 1.0
    assert g[1] ** 2 == pytest.approx(0.5) and g[2] ** 2 == pytest.approx(0.5)
    assert 20 * np.log10(g[3]) == pytest.approx(CFG.back_lobe_db)


def test_point_reflector_range_and_phase():
    """A static point at d: envelope peak at d and SPEC's phase exp(-j 4 pi f_c d / c)."""
    d1, d2 = 2.5, 2.5123
    frames = []
    for d in (d1, d2):
        scene = Scene([], np.array([[0.0, d]]), np.array([1.0]))
        cfg = X4Config(leakage_amplitude=0.0)
        frames.append(simulate_capture(scene, np.zeros(2), 90.0, 2, rng=np.random.default_rng(3), snr_db=QUIET, cfg=cfg)[0])
    assert _peak_range(frames[0]) == pytest.approx(d1, abs=1e-6)
    assert _peak_range(frames[1]) == pytest.approx(d2, abs=1e-6)
    k = int(np.argmax(np.abs(frames[0])))
    want = -4 * np.pi * CFG.carrier_hz * (d2 - d1) / C
    got = np.angle(frames[1][k] / frames[0][k])
    assert np.angle(np.exp(1j * (got - want))) == pytest.approx(0.0, abs=1e-6)
    # amplitude follows 1/R^2 (two-way spreading) against the 0.5 m^2 reference at 3 m
    want_amp = CFG.reference_amplitude * np.sqrt(1.0 / 0.5) * (3.0 / d1) ** 2
    assert _peak(frames[0])[1] == pytest.approx(want_amp, rel=1e-6)


def test_rf_chain_matches_closed_form():
    """Sampling at 23.328 GS/s, mixing, low-pass and decimation by 8 give the closed-form baseband."""
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.5, 8.0, (2, 4))
    amps = rng.normal(size=(2, 4)) + 1j * rng.normal(size=(2, 4))
    fast = baseband_frames(ranges, amps, CFG)
    exact = rf_chain_frames(ranges, amps, CFG)
    assert np.abs(fast - exact).max() < 0.01 * np.abs(fast).max()


def test_simulate_capture_exact_method_agrees():
    scene = Scene([Person(0.3, 2.0)], np.array([[1.0, 4.0]]), np.array([2.0]))
    a = simulate_capture(scene, np.zeros(2), 90.0, 3, rng=np.random.default_rng(1), snr_db=QUIET)
    b = simulate_capture(scene, np.zeros(2), 90.0, 3, rng=np.random.default_rng(1), snr_db=QUIET, method="exact")
    assert np.abs(a - b).max() < 0.01 * np.abs(a).max()
    with pytest.raises(ValueError, match="method='slow'; valid"):
        simulate_capture(scene, np.zeros(2), 90.0, 3, rng=np.random.default_rng(1), method="slow")


def test_noise_level():
    f = simulate_capture(Scene([]), np.zeros(2), 90.0, 400, rng=np.random.default_rng(2), snr_db=20.0,
                         cfg=X4Config(leakage_amplitude=0.0))
    assert np.std(f[:, 20:]) == pytest.approx(CFG.reference_amplitude * noise_sigma(20.0), rel=0.03)


def test_slab_normal_incidence_shift_is_n_minus_1_times_d():
    """25 cm brick wall: extra range (sqrt(eps_r) - 1) d = 18.3 cm for the default eps_r 3 (10-20 cm)."""
    w = Wall(offset_m=1.2, thickness_m=0.25)
    p = slab_path(np.zeros(2), np.array([0.0, 3.0]), w)
    extra = float(p["electrical_m"] - 3.0)
    assert extra == pytest.approx((np.sqrt(3.0) - 1) * 0.25, abs=1e-9)
    assert 0.10 <= extra <= 0.20
    assert bool(p["crosses"])


@pytest.mark.parametrize("target", [(1.3, 3.1), (-2.0, 2.4), (0.4, 5.0)])
def test_slab_ray_obeys_snell_and_fermat(target):
    """The returned ray is the stationary-time path: Snell's law at both faces, minimal electrical length."""
    w = Wall(offset_m=1.0, thickness_m=0.25, eps_r=4.5)
    radar = np.array([0.2, 0.0])
    tgt = np.array(target)
    p = slab_path(radar, tgt, w)
    n = np.sqrt(4.5)

    def electrical(u):
        a = np.array([u[0], 1.0])
        b = np.array([u[1], 1.25])
        return np.linalg.norm(a - radar) + n * np.linalg.norm(b - a) + np.linalg.norm(tgt - b)

    best = minimize(electrical, x0=[radar[0], tgt[0]], method="Nelder-Mead",
                    options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
    assert float(p["electrical_m"]) == pytest.approx(best.fun, abs=1e-7)
    dep = p["departure"]
    sin_i = abs(dep[0])
    a = radar + dep * (1.0 - radar[1]) / dep[1]  # entry point
    b = np.array([best.x[1], 1.25])
    sin_t = abs(b[0] - a[0]) / np.linalg.norm(b - a)
    assert sin_i == pytest.approx(n * sin_t, abs=1e-5)


def test_slab_attenuates_and_no_wall_on_near_side():
    w = Wall(offset_m=1.2)
    p = slab_path(np.zeros(2), np.array([[0.0, 3.0], [0.0, 1.0]]), w)
    assert 0 < p["amplitude"][0] < 1
    assert p["amplitude"][1] == 1.0 and p["electrical_m"][1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="eps_r=0.5"):
        Wall(offset_m=1.0, eps_r=0.5)


def test_simulated_wall_shifts_the_echo_by_the_slab_formula():
    """Through the wall the envelope peak of a point moves by the slab formula's extra range."""
    cfg = X4Config(leakage_amplitude=0.0)
    pt = np.array([[0.0, 3.0]])
    los = simulate_capture(Scene([], pt, np.array([1.0])), np.zeros(2), 90.0, 1, rng=np.random.default_rng(0),
                           snr_db=QUIET, cfg=cfg)[0]
    # wall face echo sits at 1.2 m, far from 3 m
    ttw = simulate_capture(Scene([], pt, np.array([1.0]), Wall(offset_m=1.2)), np.zeros(2), 90.0, 1,
                           rng=np.random.default_rng(0), snr_db=QUIET, cfg=cfg)[0]
    shift = _peak_range(ttw, 3.1) - _peak_range(los, 3.0)
    assert shift == pytest.approx((np.sqrt(3.0) - 1) * 0.25, abs=2e-3)
    # two-way: Fresnel (4 n / (1 + n)^2)^2 and absorption exp(-2 alpha d)
    w = Wall(offset_m=1.2)
    want = (4 * w.n / (1 + w.n) ** 2) ** 2 * np.exp(-2 * w.alpha_np_per_m * 0.25)
    assert _peak(ttw, 3.1)[1] / _peak(los, 3.0)[1] == pytest.approx(want, rel=1e-6)


def test_multipath_image_method():
    """First-order bounce off a side wall: one-way range (L1 + L2) / 2 from the radar's image; a wall
    behind the person (forward scattering through the body) returns nothing; a slab adds its extra
    length on both legs."""
    person = np.array([[1.0, 3.0]])
    side = Reflector((3.0, 0.0), 180.0, 0.3)
    a, r = multipath_echo(np.zeros(2), 90.0, person, np.array([0.5]), None, side, CFG)
    assert r[0] == pytest.approx((np.hypot(1, 3) + np.hypot(5, 3)) / 2, abs=1e-12)
    assert 0 < a[0] < 1
    far = Reflector((0.0, 5.5), -90.0, 0.4)
    a_far, r_far = multipath_echo(np.zeros(2), 90.0, np.array([[0.0, 3.0]]), np.array([0.5]), None, far, CFG)
    assert r_far[0] == pytest.approx((3.0 + 8.0) / 2) and a_far[0] == pytest.approx(0.0, abs=1e-12)
    w = Wall(offset_m=1.2)
    _, r_w = multipath_echo(np.zeros(2), 90.0, person, np.array([0.5]), w, side, CFG)
    legs = slab_path(np.zeros(2), person[0], w)["electrical_m"] + slab_path(np.array([6.0, 0.0]), person[0], w)["electrical_m"]
    assert r_w[0] == pytest.approx(float(legs) / 2, abs=1e-9)
    mirrored = far.mirror_wall(w)
    assert mirrored.offset_m == pytest.approx(-(11.0 - 1.2)) and mirrored.normal_deg == pytest.approx(-90.0)


def test_breathing_moves_the_chest():
    p = Person(0.0, 2.0, breath_amp_m=0.005, breath_hz=0.25, facing_deg=-90.0, sway_amp_m=0.0)
    from radarflow.ops.uwb_sim import person_positions

    xy = person_positions(p, np.arange(0, 40, 1 / 17))
    assert 0.006 < np.ptp(xy[:, 1]) <= 0.01
    assert np.ptp(xy[:, 0]) < 1e-12
    spec = np.abs(np.fft.rfft(xy[:, 1] - xy[:, 1].mean()))
    f = np.fft.rfftfreq(len(xy), 1 / 17)
    assert 0.15 < f[np.argmax(spec)] < 0.35


# ------------------------------------------------------------------- scenarios


def test_scenarios_registered():
    load_all()
    assert {"ttw-los", "ttw-wall"} <= set(SCENARIOS)
    assert {"positions", "rotation", "people", "duration_s"} <= set(SCENARIOS["ttw-wall"].options)


def test_ttw_manifest_and_captures():
    exp = build_ttw(4, {"positions": "5", "rotation": "true", "people": "4", "duration_s": "2"}, wall=True)
    m = parse_manifest(exp.manifest)
    assert m.kind == "uwb" and len(m.radars[0].poses) == 5
    np.testing.assert_allclose([[p.x, p.y] for p in m.radars[0].poses], radar_positions(5))
    assert np.ptp([p.x for p in m.radars[0].poses]) == 4.0
    assert sorted({c.orientation_deg for c in m.captures}) == [30.0 * k for k in range(12)]
    assert len(m.captures) == 60 and len(exp.captures) == 60
    assert all(c.options["fps"] == 17.0 for c in m.captures)
    people = [o for o in m.truth[0].objects if o.kind == "human"]
    assert len(people) == 4
    assert [o.role for o in m.truth[0].objects if o.kind == "plane"] == ["clutter"]
    cap = exp.captures[0]
    assert cap.format == "xethru-datafloat"
    fr, fc = cap.arrays["frames"], cap.writer_kwargs["frame_counter"]
    assert fr.dtype == np.complex64 and fr.shape == (len(fc), CFG.n_bins)
    assert np.all(np.diff(fc) >= 1) and np.any(np.diff(fc) > 1)  # a few dropped frames
    assert fc[-1] - fc[0] + 1 == 34


def test_ttw_deterministic_for_a_seed():
    a = build_ttw(7, {"duration_s": "1"}, wall=False)
    b = build_ttw(7, {"duration_s": "1"}, wall=False)
    c = build_ttw(8, {"duration_s": "1"}, wall=False)
    for x, y in zip(a.captures, b.captures):
        np.testing.assert_array_equal(x.arrays["frames"], y.arrays["frames"])
    assert a.manifest == b.manifest
    assert not np.array_equal(a.captures[0].arrays["frames"], c.captures[0].arrays["frames"])


def test_ttw_people_sit_close_together():
    for seed in range(3):
        tr = truth_xy(build_ttw(seed, {"people": "5", "duration_s": "0.5"}, wall=False), "t000")
        d = np.linalg.norm(tr[:, None] - tr[None], axis=-1)[np.triu_indices(5, 1)]
        assert d.min() >= 0.55 and d.max() < 3.0


@pytest.mark.parametrize("bad, msg", [
    ({"positions": "4"}, "positions=4.*valid values are 3 and 5"),
    ({"people": "7"}, "people=7.*3, 4, 5"),
    ({"rotation": "maybe"}, "rotation='maybe'.*true or false"),
    ({"colour": "red"}, "no option 'colour'"),
    ({"duration_s": "x"}, "duration_s='x'"),
])
def test_ttw_bad_options(bad, msg):
    with pytest.raises(ValueError, match=msg):
        build_ttw(0, bad, wall=False)


def test_simulated_dataset_follows_the_uwb_schema():
    exp = build_ttw(1, {"duration_s": "3", "background": "true"}, wall=True)
    ds = simulated_dataset(exp)
    validate(ds)
    assert ds.sizes["pose"] == 3 and list(ds.trial.values) == ["t000"]
    assert int((~ds.frame_valid).sum()) >= 3 * 2
    assert bool(ds.iq.isnull().all("range_bin").equals(~ds.frame_valid))
    assert [c.get("background", False) for c in exp.manifest["captures"]].count(True) == 3


def test_docstring_examples():
    import doctest

    import radarflow.ops.uwb_sim as mod

    res = doctest.testmod(mod)
    assert res.attempted >= 2 and res.failed == 0
