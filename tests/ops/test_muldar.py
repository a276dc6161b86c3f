"""MULDAR fusion (eq. 3), baselines, ghost removal and presets on SPEC section 1 test data."""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pydantic
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from muldar_synth import RX_OFFSETS, Scatterer, make_scene  # noqa: E402

from radarflow.ops.muldar import MuldarParams, group_images, muldar_image  # noqa: E402

TARGET = (-0.1, 1.1)
BOARD = (0.25, 1.0)  # specular: reflects radar 1 <-> radar 2 only
GHOST = (-0.1, 1.45)  # mirror image of TARGET, seen by the monostatic channels only
GRID = dict(grid_x_m=(-0.4, 0.4), grid_y_m=(0.8, 1.6), grid_shape=(48, 48))


def _near(dets, xy, tol):
    return [d for d in dets if np.hypot(d.x_m - xy[0], d.y_m - xy[1]) <= tol]


@pytest.fixture(scope="module")
def board_scene():
    scats = [Scatterer(TARGET, 1.0), Scatterer(BOARD, 5.0, pairs={(1, 2), (2, 1)})]
    return make_scene(scats, n_frame=3, noise=0.05, seed=2)[0]


@pytest.fixture(scope="module")
def ghost_scene():
    scats = [Scatterer(TARGET, 1.0), Scatterer(GHOST, 1.5, pairs={(0, 0), (1, 1), (2, 2)})]
    return make_scene(scats, n_frame=3, noise=0.05, seed=3)[0]


def test_params_presets_and_overrides():
    d = MuldarParams().resolved()
    assert (d.lambda_mono, d.threshold, d.grid_shape, d.upsample, d.ghost_removal) == (1.0, 0.5, (192, 192), 16, True)
    r = MuldarParams(preset="reference").resolved()
    assert (r.lambda_mono, r.grid_shape, r.upsample, r.fov_half_angle_deg, r.ghost_removal) == (
        3.0,
        (128, 128),
        4,
        None,
        False,
    )
    assert MuldarParams(preset="reference", lambda_mono=1.5).resolved().lambda_mono == 1.5
    with pytest.raises(pydantic.ValidationError, match="extra"):
        MuldarParams(lambda_multi=2.0)
    with pytest.raises(pydantic.ValidationError):
        MuldarParams(preset="paper")


def test_specular_board_in_muldar_not_in_mono(board_scene):
    res = muldar_image(board_scene, MuldarParams(**GRID))
    assert _near(res.by_variant("muldar"), BOARD, 0.03)
    assert _near(res.by_variant("multi"), BOARD, 0.03)
    assert not _near(res.by_variant("mono"), BOARD, 0.1)
    assert _near(res.by_variant("mono"), TARGET, 0.03) and _near(res.by_variant("muldar"), TARGET, 0.03)
    assert set(res.maps.data_vars) == {"muldar", "mono", "multi", "ghost"}
    assert res.maps["muldar"].attrs["units"] == "1" and res.maps.x.attrs["units"] == "m"


def test_mono_ghost_removed_in_muldar(ghost_scene):
    res = muldar_image(ghost_scene, MuldarParams(**GRID))
    assert _near(res.by_variant("mono"), GHOST, 0.03)
    assert not _near(res.by_variant("muldar"), GHOST, 0.06)
    assert _near(res.by_variant("muldar"), TARGET, 0.03)
    assert res.maps["ghost"].values.any()
    kept = muldar_image(ghost_scene, MuldarParams(**GRID, ghost_removal=False))
    assert _near(kept.by_variant("muldar"), GHOST, 0.03)  # the ghost step, not the threshold, removed it


def test_fast_matches_exact(board_scene):
    grid = dict(grid_x_m=(-0.3, 0.35), grid_y_m=(0.9, 1.25), grid_shape=(14, 18))
    fast = group_images(board_scene, MuldarParams(**grid))
    exact = group_images(board_scene, MuldarParams(**grid, method="exact"))
    assert np.abs(fast - exact).max() / np.abs(exact).max() < 1e-3


def test_fusion_is_eq3_with_lambdas(board_scene):
    p = MuldarParams(**GRID, lambda_mono=2.5, lambda_bistatic=0.5, fov_half_angle_deg=180.0)
    res = muldar_image(board_scene, p)
    mag = np.abs(group_images(board_scene, p))
    np.testing.assert_allclose(res.maps["mono"].values, mag[:3].sum(0), rtol=1e-5)
    np.testing.assert_allclose(res.maps["multi"].values, mag[3:].sum(0), rtol=1e-5)
    np.testing.assert_allclose(res.maps["muldar"].values, 2.5 * mag[:3].sum(0) + 0.5 * mag[3:].sum(0), rtol=1e-5)
    peak = res.maps["muldar"].values.max()
    assert all(d.score > 0.5 for d in res.by_variant("muldar"))
    assert len(res.by_variant("muldar")) == int((res.maps["muldar"].values > 0.5 * peak).sum())


def test_fov_mask_zeroes_behind_radars():
    scene = make_scene([Scatterer(TARGET, 1.0)], n_frame=1, seed=4)[0]
    behind = MuldarParams(grid_x_m=(-0.3, 0.0), grid_y_m=(-1.2, -0.9), grid_shape=(6, 6))  # behind all three
    res = muldar_image(scene, behind)
    assert all((res.maps[v].values == 0).all() for v in ("muldar", "mono", "multi"))
    open_ = muldar_image(scene, behind.model_copy(update={"fov_half_angle_deg": 180.0}))
    assert (open_.maps["mono"].values > 0).all()


def test_reference_preset_runs_and_finds_target(board_scene):
    res = muldar_image(board_scene, MuldarParams(preset="reference", **GRID))
    assert _near(res.by_variant("muldar"), TARGET, 0.04)
    m = res.maps
    np.testing.assert_allclose(m["muldar"].values, 3 * m["mono"].values + m["multi"].values, rtol=1e-5)


def test_rx_start_offsets_option_replaces_missing_start_freqs():
    """Real recordings hold one start frequency; the option gives the coarse alignment back."""
    scene = make_scene([Scatterer(TARGET, 1.0)], n_frame=2, store_offsets=False, seed=5)[0]
    p = MuldarParams(**GRID, rx_start_offsets_hz=RX_OFFSETS.tolist())
    res = muldar_image(scene, p)
    assert _near(res.by_variant("muldar"), TARGET, 0.03)
    scene.attrs["rx_start_offsets_hz"] = "[[0, 1e6], [0, 0]]"
    with pytest.raises(ValueError, match=r"rx_start_offsets_hz has shape \(2, 2\)"):
        muldar_image(scene, MuldarParams(**GRID))


def test_numpy_and_dask_agree(board_scene):
    lazy = board_scene.copy()
    lazy["iq"] = board_scene["iq"].chunk({"frame": 2, "tx_config": 4})
    a = muldar_image(board_scene, MuldarParams(**GRID)).maps
    b = muldar_image(lazy, MuldarParams(**GRID)).maps
    for v in ("muldar", "mono", "multi"):
        np.testing.assert_allclose(b[v].values, a[v].values, atol=1e-5 * float(a[v].max()))


def test_bad_slot_weights_are_named(board_scene):
    bad = board_scene.copy(deep=True)
    bad["tx_weights"].values[0, 0, 1] = 1.0
    with pytest.raises(ValueError, match=r"slot 0: transmitting radar 0 uses TX elements \[0, 1\]"):
        muldar_image(bad, MuldarParams(**GRID))


def test_silent_slots_are_skipped():
    """Car scenes: a slot whose transmitter is absent has tx_config_radar = -1 and zero weights."""
    scene = make_scene([Scatterer(TARGET, 1.0)], n_frame=2, seed=6)[0].copy(deep=True)
    scene["tx_config_radar"].values[2:4] = -1
    scene["tx_weights"].values[:, 2:4] = 0
    p = MuldarParams(**GRID)
    g = np.abs(group_images(scene, p))
    assert g[1].max() == 0 and g[3].max() > 0  # radar 1's mono group is empty; pair (0, 1) keeps 1 -> 0 ... 0 -> 1
    res = muldar_image(scene, p)
    assert _near(res.by_variant("muldar"), TARGET, 0.03)


def test_a_sync_locked_on_a_reflection_is_reported_not_silent():
    """With the direct path present the synchronised tone comes from the other radar (coherence 1); with it
    below the noise the sync locks on the strongest reflection and the result says so, naming the pairs."""
    from radarflow.ops.muldar import SYNC_COHERENCE_MIN, averaged_signals

    scats = [Scatterer(TARGET, 1.0)]
    ok = make_scene(scats, n_frame=2, noise=0.05, seed=4)[0]
    sig = averaged_signals(ok, MuldarParams(**GRID))
    coh = np.array(json.loads(sig.attrs["direct_path_coherence"]), float)
    assert np.isnan(coh).sum() == 6 and np.nanmin(coh) > 0.99  # 3 radars x 2 monostatic slots are NaN
    assert muldar_image(ok, MuldarParams(**GRID)).extra["warnings"] == []
    blocked = make_scene(scats, n_frame=2, noise=0.05, seed=4, direct_amp=0.0)[0]
    res = muldar_image(blocked, MuldarParams(**GRID))
    coh = np.array(json.loads(averaged_signals(blocked, MuldarParams(**GRID)).attrs["direct_path_coherence"]), float)
    assert np.nanmax(coh) < SYNC_COHERENCE_MIN
    assert len(res.extra["warnings"]) == 3 and all("direct-path sync locked on a tone" in w for w in res.extra["warnings"])
    assert json.loads(res.maps.attrs["warnings"]) == res.extra["warnings"]
    assert "radars 'r0' and 'r1'" in res.extra["warnings"][0]
