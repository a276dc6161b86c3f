"""MULDAR section 6.5 on simulated data: the monostatic multipath ghost of ``muldar-ghost`` is gone in MULDAR.

The scene (two metal boards at right angles, not touching) goes through the FMCW simulator, the MulDar
writer and the ingest like any recording; the ghost is the boards' double bounce (order 2), which every
monostatic radar receives as a reflector at the virtual apex ``GHOST_XY`` (empty space).
"""

from __future__ import annotations

import numpy as np
import pytest

from radarflow.catalog.store import Store
from radarflow.flows.simulate import simulate
from radarflow.ops.muldar import MuldarParams, muldar_image
from radarflow.ops.scenarios_muldar import GHOST_XY, ghost_scene

GRID = dict(grid_x_m=(-0.7, 0.5), grid_y_m=(0.9, 1.75), grid_shape=(72, 96))


@pytest.fixture(scope="module")
def ghost_cell(tmp_path_factory):
    root = tmp_path_factory.mktemp("ghost")
    manifest = simulate("muldar-ghost", root / "sim", seed=0, overrides={"frames": "2", "facet_m": "0.02"})
    store = Store(str(root / "store"))
    store.ingest(manifest)
    return store.open("muldar-ghost").isel(trial=0, pose=0, orientation=0)


def _near(dets, xy, tol):
    return [d for d in dets if np.hypot(d.x_m - xy[0], d.y_m - xy[1]) <= tol]


def test_ghost_scene_geometry():
    b0, b1 = ghost_scene().objects
    for b in (b0, b1):  # the boards stop 0.2 m short of the apex, so the ghost lies in empty space
        assert min(np.hypot(*(np.asarray(p) - GHOST_XY)) for p in b.points) == pytest.approx(0.2)
    d0, d1 = (np.subtract(*b.points) for b in (b0, b1))
    assert abs(np.dot(d0, d1)) < 1e-9  # right angle: a dihedral


def test_mono_ghost_is_gone_in_muldar(ghost_cell):
    res = muldar_image(ghost_cell, MuldarParams(**GRID))
    mono = _near(res.by_variant("mono"), GHOST_XY, 0.08)
    assert mono and max(d.score for d in mono) > 0.9  # the ghost is the strongest thing in the Mono image
    assert not _near(res.by_variant("muldar"), GHOST_XY, 0.12)
    assert not _near(res.by_variant("multi"), GHOST_XY, 0.12)
    b1 = np.mean(ghost_scene().objects[1].points, axis=0)
    assert _near(res.by_variant("muldar"), b1, 0.05)  # the board Mono cannot see
    ghost_level = float(res.maps["muldar"].sel(x=GHOST_XY[0], y=GHOST_XY[1], method="nearest"))
    assert ghost_level < 0.25 * float(res.maps["muldar"].max())
    # section 6.5's "simple thresholding": the fusion, not the explicit ghost step, removes it
    plain = muldar_image(ghost_cell, MuldarParams(**GRID, ghost_removal=False))
    assert not _near(plain.by_variant("muldar"), GHOST_XY, 0.12)
