"""Physics checks of the FMCW forward model against SPEC section 1 (no imaging code involved)."""

from __future__ import annotations

import numpy as np
import pytest

from radarflow.ops.fmcw_sim import (
    BistaticClock,
    FmcwChirp,
    RadarPose,
    channel_response,
    counts_per_amplitude,
    draw_clocks,
    if_response,
    main_lobe_contains,
    path_lengths,
    simulate_multistatic,
    simulate_radar,
    tdm_weights,
    trace_paths,
)
from radarflow.ops.scenarios_hydra import HYDRA_CHIRP, beam_weights
from radarflow.ops.scenarios_muldar import MULDAR_CHIRP
from radarflow.ops.scene import PointObject, Polyline, Scene, build_arrays
from radarflow.schemas.conventions import C, fmcw_model

NOISELESS = 300.0  # snr_db: noise RMS 1e-12 counts


def _matched(y: np.ndarray, L: float, chirp: FmcwChirp) -> complex:
    """SPEC section 1 exact estimate ``(1/W) sum_n y[n] conj(model_n(L))``."""
    m = fmcw_model(np.array(L), chirp.sample_times, chirp.start_freq_hz, chirp.slope_hz_per_s)
    return complex(np.mean(y * np.conj(m)))


def test_monostatic_point_range_peak_and_phase():
    """A cylinder at a known place: range-FFT peak at S L / c and the SPEC phase (TDM, AWR1843BOOST)."""
    radar = RadarPose("ti-awr1843boost", 0.0, 0.0, 90.0)
    chirp = FmcwChirp(77e9, 60e12, 10e6, 256, 6e-6, 7e-6, 40e-6, hpf_hz=())
    sa = build_arrays(Scene((PointObject("c", "cylinder", 0.4, 2.0, radius=0.05),)))
    cap = simulate_radar(sa, radar, chirp, tdm_weights(3, [0, 2]), n_frames=1, n_chirps=1,
                         rng=np.random.default_rng(0), snr_db=NOISELESS, max_order=1)
    assert cap.paths.stats["order1"] == 1
    tx, rx = radar.elements()
    glint = cap.paths.first[0]
    centre = np.array([0.4, 2.0])
    # the glint lies on the circle, on the side facing the radar
    assert np.linalg.norm(glint - centre) == pytest.approx(0.05, abs=1e-9)
    assert np.linalg.norm(glint) < np.linalg.norm(centre)
    for c, t in enumerate([0, 2]):
        for r in range(4):
            y = cap.iq[c, 0, 0, r].astype(complex)
            L = np.linalg.norm(tx[t] - glint) + np.linalg.norm(glint - rx[r])
            nfft = 8192
            peak = np.argmax(np.abs(np.fft.fft(y, nfft)))
            f_beat = chirp.slope_hz_per_s * L / C
            assert peak == pytest.approx(f_beat / chirp.sample_rate_hz * nfft, abs=1.0)
            est = _matched(y, L, chirp)
            expected = cap.paths.amp[0] * counts_per_amplitude(chirp.wavelength_m) * if_response(
                np.array([chirp.slope_hz_per_s * cap.paths.ref_length(radar.xy, radar.xy)[0] / C]), chirp)[0]
            assert abs(est - expected) < 1e-6 * abs(expected)
            # half a wavelength more path turns the phase by pi
            est2 = _matched(y, L + chirp.wavelength_m / 2, chirp)
            assert abs(np.angle(est2 / est)) == pytest.approx(np.pi, abs=0.05)


def test_fast_and_exact_channel_agree_multibounce():
    radar = RadarPose("ti-awr2243-cascade")
    scene = Scene((PointObject("c1", "cylinder", 0.0, 2.0), PointObject("c2", "cylinder", -1.3, 1.5),
                   PointObject("c3", "cylinder", 0.7, -1.3)), 0.05)
    sa = build_arrays(scene)
    paths = trace_paths(sa, radar, radar, wavelength=HYDRA_CHIRP.wavelength_m, max_order=3)
    assert {1, 2, 3} <= set(paths.order.tolist())
    tx, rx = radar.elements()
    fast = channel_response(paths, tx[3:], rx, HYDRA_CHIRP)
    exact = channel_response(paths, tx[3:], rx, HYDRA_CHIRP, method="exact")
    assert np.max(np.abs(fast - exact)) < 1e-4 * np.max(np.abs(exact))


def test_trace_third_order_numba_equals_numpy():
    radar = RadarPose("ti-awr2243-cascade")
    scene = Scene((PointObject("c1", "cylinder", 0.0, 2.0), PointObject("h", "human", -1.5, 1.0),
                   Polyline("w", "wall", ((-2.0, 3.0), (2.0, 3.0)), "concrete", 2.0)), 0.1)
    sa = build_arrays(scene, seed=3)
    a = trace_paths(sa, radar, radar, wavelength=HYDRA_CHIRP.wavelength_m, max_order=3)
    b = trace_paths(sa, radar, radar, wavelength=HYDRA_CHIRP.wavelength_m, max_order=3, method="exact")
    ka = {tuple(r): v for r, v in zip(a.ids.tolist(), a.amp)}
    kb = {tuple(r): v for r, v in zip(b.ids.tolist(), b.amp)}
    assert ka.keys() == kb.keys() and a.stats["order3"] > 0
    assert max(abs(ka[k] - kb[k]) for k in ka) < 1e-12 * max(abs(v) for v in ka.values())


def test_multibounce_path_lengths_and_behind_radar():
    """Hydra Fig. 11: radar -> C1 -> C3 -> C1 -> radar exists for C3 behind the radar."""
    radar = RadarPose("ti-awr2243-cascade")
    c1, c3 = np.array([0.0, 2.0]), np.array([0.75, -1.3])
    sa = build_arrays(Scene((PointObject("c1", "cylinder", *c1), PointObject("c3", "cylinder", *c3))))
    p = trace_paths(sa, radar, radar, wavelength=HYDRA_CHIRP.wavelength_m, max_order=3)
    L = p.ref_length(radar.xy, radar.xy)
    a = 0.05
    triple = 2 * (np.linalg.norm(c1) - a) + 2 * (np.linalg.norm(c1 - c3) - 2 * a)
    sel = (p.order == 3) & (p.ids[:, 0] == 0) & (p.ids[:, 1] == 1) & (p.ids[:, 2] == 0)
    assert sel.sum() == 1
    assert L[sel][0] == pytest.approx(triple, abs=2e-3)
    # C3 behind the radar gives no single bounce worth anything (element pattern floor)
    single = {int(i): abs(v) for i, v, o in zip(p.ids[:, 0], p.amp, p.order) if o == 1}
    assert single[1] < 0.1 * single[0]


def test_occluded_single_bounce_is_dropped():
    radar = RadarPose("ti-awr2243-cascade")
    scene = Scene((PointObject("h", "human", 0.0, 3.0), Polyline("w", "wall", ((-0.5, 1.5), (0.5, 1.5)), "drywall", 2.0)))
    sa = build_arrays(scene)
    p = trace_paths(sa, radar, radar, wavelength=HYDRA_CHIRP.wavelength_m, max_order=1)
    human = int(np.nonzero(~sa.is_facet)[0][0])
    assert human not in p.ids[p.order == 1, 0].tolist()
    p2 = trace_paths(build_arrays(scene.without("w")), radar, radar, wavelength=HYDRA_CHIRP.wavelength_m, max_order=1)
    assert p2.ids[:, 0].tolist() == [0]


def test_tx_beamforming_peaks_at_steered_angle():
    """Cascade, 6-bit phase shifters: the received energy of a point target peaks where the beam points."""
    radar = RadarPose("ti-awr2243-cascade")
    w = beam_weights([20.0])
    ph = np.angle(w[0, 3:]) / np.deg2rad(5.625)
    assert np.allclose(ph, np.round(ph), atol=1e-9)  # quantised to 5.625 deg
    az = np.arange(-40.0, 41.0, 2.0)
    energy = []
    for a in az:
        xy = (-3.0 * np.sin(np.deg2rad(a)), 3.0 * np.cos(np.deg2rad(a)))
        sa = build_arrays(Scene((PointObject("c", "cylinder", *xy),)))
        cap = simulate_radar(sa, radar, HYDRA_CHIRP, w, n_frames=1, n_chirps=1, rng=np.random.default_rng(0),
                             snr_db=NOISELESS, max_order=1)
        energy.append(np.sum(np.abs(cap.clean) ** 2))
    energy = np.asarray(energy)
    # the 2-lambda TX pitch makes grating lobes every 0.5 in sin(theta) (Hydra Fig. 2): 20 deg and -9.1 deg
    window = np.abs(np.sin(np.deg2rad(az)) - np.sin(np.deg2rad(20.0))) < 0.25
    assert az[window][np.argmax(energy[window])] == pytest.approx(20.0, abs=2.0)
    assert energy[window].max() > 30 * energy[np.argmin(np.abs(az + 20))]
    grating = np.rad2deg(np.arcsin(np.sin(np.deg2rad(20.0)) - 0.5))
    assert energy[np.argmin(np.abs(az - grating))] > 0.3 * energy[window].max()
    inside = main_lobe_contains(radar, [20.0], np.array([[-3 * np.sin(np.deg2rad(20)), 3 * np.cos(np.deg2rad(20))],
                                                          [-3 * np.sin(np.deg2rad(30)), 3 * np.cos(np.deg2rad(30))]]),
                                HYDRA_CHIRP)
    assert inside.tolist() == [True, False]


def test_bistatic_after_removing_known_offsets():
    """Two BOOSTs with separate clocks: after removing df, phi the target sits at its bistatic length."""
    radars = [RadarPose("ti-awr2243boost", 0.0, 0.0, 60.0), RadarPose("ti-awr2243boost", 1.2, 0.0, 120.0)]
    chirp = MULDAR_CHIRP
    target = np.array([0.6, 1.5])
    sa = build_arrays(Scene((PointObject("c", "cylinder", *target),)))
    rng = np.random.default_rng(5)
    clocks = draw_clocks(radars, chirp, np.array([[0.0, 0.6e6], [0.9e6, 0.0]]), rng, jitter_s=1e-9)
    slots = [(0, 0), (0, 1), (1, 0), (1, 1)]
    iq, info = simulate_multistatic(sa, radars, chirp, slots, clocks, n_frames=4, rng=rng, snr_db=NOISELESS,
                                    max_order=1, method="exact")
    tn = chirp.sample_times
    S = chirp.slope_hz_per_s
    y = iq[1][0, :, 0].astype(complex)  # radar 1 receives radar 0's TX0 (slot 0): (frame, rx, sample)
    clk = clocks[(0, 1)]
    tx0 = radars[0].elements()[0][0]
    rx1 = radars[1].elements()[1]
    for f in range(4):
        eps, phi, df = info["eps_s"][1][0, f], info["phi"][1][0, f], info["df_hz"][1][0, f]
        assert df == pytest.approx(clk.df_hz(S, np.array([eps]))[0])
        # direct-path beat lands inside the one-sided IF band
        f_direct = S * np.linalg.norm(tx0 - rx1[0]) / C + df
        assert 0.25 * chirp.sample_rate_hz < f_direct < 0.65 * chirp.sample_rate_hz
        z = y[f] * np.exp(-1j * (2 * np.pi * df * tn + phi))
        delta = clk.delta0_s + eps
        p = info["paths"][(0, 1)]
        lengths = path_lengths(p, tx0[None], rx1)[:, 0]  # (path, rx)
        for r in range(4):
            L_tgt = lengths[~p.direct, r][0]
            # the remaining signal is the SPEC bistatic model: f0_tx tau + S tau (t_n + delta) - S tau^2/2
            def model(L, delta=delta):
                return np.exp(2j * np.pi * (chirp.start_freq_hz * L / C + S * L / C * (tn + delta) - S * (L / C) ** 2 / 2))

            Ld = np.linalg.norm(tx0 - rx1[r])
            spec = np.abs(np.fft.fft(z[r] * np.conj(model(Ld)), 4096))
            assert np.argmax(spec) == 0  # direct path at zero beat after removing it
            est = np.array([abs(np.mean(z[r] * np.conj(model(L)))) for L in L_tgt + np.linspace(-0.3, 0.3, 61)])
            # the target's peak (away from the direct path) lies at its bistatic length within 1 cm
            assert abs(np.linspace(-0.3, 0.3, 61)[np.argmax(est)]) <= 0.011
            assert np.linalg.norm(tx0 - target) + np.linalg.norm(target - rx1[r]) - L_tgt == pytest.approx(0.1, abs=0.01)


def test_if_response_shape():
    ch = HYDRA_CHIRP
    f = np.array([10e3, 175e3, 2e6, 0.9 * ch.sample_rate_hz, -1e6])
    h = if_response(f, ch)
    assert h[0] < 0.01 and 0.3 < h[1] < 0.7 and h[2] > 0.9
    assert h[3] == pytest.approx(np.sqrt(0.5) * h[2], rel=0.05)
    assert h[4] < 10 ** (-29 / 20)


def test_deterministic_for_a_seed():
    radar = RadarPose("ti-awr2243-cascade")
    sa = build_arrays(Scene((PointObject("h", "human", 0.5, 2.0),)), seed=1)
    kw = dict(n_frames=1, n_chirps=2, max_order=1)
    a = simulate_radar(sa, radar, HYDRA_CHIRP, beam_weights([0.0]), rng=np.random.default_rng(7), **kw).iq
    b = simulate_radar(sa, radar, HYDRA_CHIRP, beam_weights([0.0]), rng=np.random.default_rng(7), **kw).iq
    c = simulate_radar(sa, radar, HYDRA_CHIRP, beam_weights([0.0]), rng=np.random.default_rng(8), **kw).iq
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # noise RMS matches snr_db (50 dB -> 3.16 counts)
    assert np.std(a - c) / np.sqrt(2) == pytest.approx(1000 * 10 ** (-50 / 20), rel=0.05)


def test_bad_inputs_name_the_problem():
    with pytest.raises(ValueError, match="after the ramp end"):
        FmcwChirp(77e9, 79e12, 8e6, 512, 5e-6, 5e-6, 40e-6)
    radar = RadarPose("ti-awr2243-cascade")
    sa = build_arrays(Scene((PointObject("h", "human", 0.5, 2.0),)))
    with pytest.raises(ValueError, match="expected \\(n_config, 12\\)"):
        simulate_radar(sa, radar, HYDRA_CHIRP, np.ones((1, 9)), n_frames=1, n_chirps=1, rng=np.random.default_rng())
    with pytest.raises(ValueError, match="valid: fast, exact"):
        channel_response(trace_paths(sa, radar, radar, wavelength=0.004, max_order=1), *radar.elements(),
                         HYDRA_CHIRP, method="slow")
    with pytest.raises(ValueError, match="max_order"):
        trace_paths(sa, radar, radar, wavelength=0.004, max_order=4)
    assert BistaticClock().df_hz(1e13, np.zeros(1))[0] == 0.0
    assert path_lengths is not None


def test_double_bounce_orientation_whiteboard_vs_plywood():
    """Hydra Fig. 16(b): a whiteboard's double bounce peaks at the mirror orientation (45 deg); plywood is flat-ish."""
    from radarflow.ops.scenarios_hydra import RADAR, _fig14_reflector

    psis = np.arange(0.0, 91.0, 15.0)
    rss = {}
    for kind in ("whiteboard", "plywood"):
        vals = []
        for psi in psis:
            scene = Scene((_fig14_reflector(kind, (0.0, 2.0), float(psi)), PointObject("h", "human", 2.0, 2.0)), 0.02)
            sa = build_arrays(scene, seed=0)
            p = trace_paths(sa, RADAR, RADAR, wavelength=HYDRA_CHIRP.wavelength_m, max_order=2)
            human = int(np.nonzero(~sa.is_facet)[0][0])
            dbl = (p.order == 2) & np.any(p.ids[:, :2] == human, axis=1)
            L = p.ref_length(RADAR.xy, RADAR.xy)
            vals.append(abs(np.sum(p.amp[dbl] * np.exp(2j * np.pi * L[dbl] / HYDRA_CHIRP.wavelength_m))))
        rss[kind] = np.asarray(vals)
    assert psis[np.argmax(rss["whiteboard"])] == 45.0
    spread = {k: v.max() / np.median(v) for k, v in rss.items()}
    assert spread["whiteboard"] > 3 * spread["plywood"]


def test_reuse_of_an_empty_scene_equals_a_fresh_simulation():
    """Grid scenarios evaluate the empty room once; adding a person must give the same baseband as from scratch."""
    from radarflow.ops.scenarios_hydra import RADAR, u_staircase

    env = Scene(u_staircase().objects, 0.2)
    full = env + Scene((PointObject("h", "human", 0.3, 2.0),))  # in view: adds paths and blocks some
    w = beam_weights([-10.0, 10.0])
    kw = dict(n_frames=1, n_chirps=1, snr_db=NOISELESS, max_order=3)
    base = simulate_radar(build_arrays(env), RADAR, HYDRA_CHIRP, w, rng=np.random.default_rng(0), **kw)
    fresh = simulate_radar(build_arrays(full), RADAR, HYDRA_CHIRP, w, rng=np.random.default_rng(0), **kw)
    reused = simulate_radar(build_arrays(full), RADAR, HYDRA_CHIRP, w, rng=np.random.default_rng(0), reuse=base, **kw)
    assert np.max(np.abs(reused.clean - fresh.clean)) < 1e-9 * np.max(np.abs(fresh.clean))
    assert np.max(np.abs(base.clean - fresh.clean)) > 1e-4 * np.max(np.abs(fresh.clean))  # the person is there


def test_breathing_moves_the_phase_of_human_paths_only():
    """A chest moving lambda/8 toward the radar shortens the round trip by lambda/4: the phase turns by -pi/2."""
    radar = RadarPose("ti-awr2243boost", 0.0, 0.0, 90.0)
    chirp = MULDAR_CHIRP
    scene = Scene((PointObject("h", "human", 0.0, 1.5), PointObject("c", "cylinder", 0.8, 2.5)))
    sa = build_arrays(scene)
    b = np.array([0.0, chirp.wavelength_m / 8])
    cap = simulate_radar(sa, radar, chirp, tdm_weights(2, [0]), n_frames=2, n_chirps=1, rng=np.random.default_rng(0),
                         snr_db=NOISELESS, max_order=1, motion={0: b})
    tx, rx = radar.elements()
    Lh = cap.paths.ref_length(radar.xy, radar.xy)
    for s, expect in ((0, -np.pi / 2), (1, 0.0)):
        L = Lh[cap.paths.ids[:, 0] == s][0]
        e0 = _matched(cap.iq[0, 0, 0, 0].astype(complex), L, chirp)
        e1 = _matched(cap.iq[0, 1, 0, 0].astype(complex), L, chirp)
        assert np.angle(e1 / e0) == pytest.approx(expect, abs=0.08)
