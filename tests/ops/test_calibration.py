"""Pose calibration (MULDAR section 5.3, eq. 1)."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from muldar_synth import POSES, Scatterer, make_scene  # noqa: E402

from radarflow.ops.calibration import calibrate_from_scenes, calibrate_poses, locate_object  # noqa: E402
from radarflow.schemas.conventions import global_to_local, local_to_global  # noqa: E402

PLACES = np.array([[-0.3, 1.0], [0.15, 1.35], [0.3, 0.85]])
TRUE = np.array(POSES)


def _perturbed():
    init = TRUE.copy()
    init[1] += [0.05 * np.cos(1.0), 0.05 * np.sin(1.0), 10.0]
    init[2] += [-0.03, 0.04, -10.0]
    return init


def test_least_squares_solves_eq1_exactly_from_exact_estimates():
    est = np.stack([global_to_local(PLACES, t[:2], t[2]) for t in TRUE])
    poses = calibrate_poses(est, _perturbed())
    np.testing.assert_allclose(poses, TRUE, atol=1e-7)


def test_locate_object_finds_a_point_in_the_local_frame():
    scene = make_scene([Scatterer(tuple(PLACES[1]), 1.0)], n_frame=1, seed=7)[0]
    want = global_to_local(PLACES[1], TRUE[2, :2], TRUE[2, 2])
    got = locate_object(scene, 2, want + [0.1, -0.08])
    assert np.hypot(*(got - want)) < 2e-3
    bigger = locate_object(scene, 2, want + [0.1, -0.08], radius_m=0.05)
    assert np.hypot(*bigger) == pytest.approx(np.hypot(*got) + 0.05, abs=1e-9)


def test_recovers_poses_perturbed_by_5cm_10deg():
    scenes = [make_scene([Scatterer(tuple(p), 1.0)], n_frame=1, noise=0.02, seed=i)[0] for i, p in enumerate(PLACES)]
    init = _perturbed()
    poses, est = calibrate_from_scenes(scenes, PLACES + 0.03, initial_poses=init)
    err_xy = np.hypot(*(poses[:, :2] - TRUE[:, :2]).T)
    err_yaw = np.abs(poses[:, 2] - TRUE[:, 2])
    assert err_xy.max() < 0.01 and err_yaw.max() < 1.0
    assert np.hypot(*(init[1:, :2] - TRUE[1:, :2]).T).min() > 0.049  # the start really was 5 cm / 10 deg off
    glob = np.stack([local_to_global(est[i], poses[i, :2], poses[i, 2]) for i in range(3)])
    assert np.abs(glob - PLACES).max() < 0.01


def test_errors():
    est = np.zeros((3, 2, 2))
    with pytest.raises(ValueError, match="needs the object at >= 3 places; got 2"):
        calibrate_poses(est, TRUE)
    with pytest.raises(ValueError, match=r"expected \(radar, place, 2\) / \(radar, 3\)"):
        calibrate_poses(np.zeros((3, 4, 2)), TRUE[:2])
