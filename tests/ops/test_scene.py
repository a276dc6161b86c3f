"""Scene geometry, materials, specular/diffuse scattering and occlusion."""

from __future__ import annotations

import numpy as np
import pytest

from radarflow.ops.fmcw_sim import RadarPose, trace_paths
from radarflow.ops.scene import (
    PointObject,
    Polyline,
    Scene,
    arc,
    board,
    build_arrays,
    leg_transmission,
    material,
    rectangle,
    scatter,
    slab_excess_length,
)
from radarflow.schemas.manifest import parse_manifest

LAM = 299_792_458.0 / 78.3e9


def _coherent_return(scene: Scene, tx: RadarPose, rx: RadarPose) -> float:
    """|sum of single-bounce amplitudes| between two radars (one element each, reference points)."""
    p = trace_paths(build_arrays(scene), tx, rx, wavelength=LAM, max_order=1, direct=False, rel_floor=0.0)
    L = p.ref_length(tx.xy, rx.xy)
    return float(abs(np.sum(p.amp * np.exp(2j * np.pi * L / LAM))))


def test_specular_board_mirror_direction_vs_oblique_monostatic():
    """MULDAR's premise: a flat metal board is bright toward the mirror direction, dark back to an oblique radar."""
    plate = Scene((board("b", (0.0, 2.0), 0.76, 0.0, "metal"),), 0.01)
    a = RadarPose("ti-awr2243boost", -1.0, 0.0, np.rad2deg(np.arctan2(2.0, 1.0)))
    b = RadarPose("ti-awr2243boost", 1.0, 0.0, np.rad2deg(np.arctan2(2.0, -1.0)))
    mirror = _coherent_return(plate, a, b)  # 26.6 deg incidence, receiver in the mirror direction
    mono_oblique = _coherent_return(plate, a, a)
    normal = _coherent_return(plate, RadarPose("ti-awr2243boost", 0.0, 0.0, 90.0), RadarPose("ti-awr2243boost", 0.0, 0.0, 90.0))
    assert mirror > 30 * mono_oblique  # > 30 dB; what is left are the PO edge returns
    assert normal > 30 * mono_oblique
    # near-field image theory: a large flat metal wall at R returns (lambda/4pi) / (2R)
    wall = Scene((board("w", (0.0, 2.0), 3.0, 0.0, "metal", height=2.0),), 0.01)
    r0 = RadarPose("ti-awr2243boost", 0.0, 0.0, 90.0)
    assert _coherent_return(wall, r0, r0) == pytest.approx(LAM / (4 * np.pi) / 4.0, rel=0.25)


def test_diffuse_material_still_returns_at_oblique_incidence():
    """Hydra's premise: rough (plywood) surfaces scatter diffusely; metal does not."""
    oblique = RadarPose("ti-awr2243boost", -1.0, 0.0, 63.4)
    front = RadarPose("ti-awr2243boost", 0.0, 0.0, 90.0)
    ratio = {}
    for m in ("wood", "metal"):
        s = Scene((board("b", (0.0, 2.0), 0.76, 0.0, m),), 0.01)
        ratio[m] = _coherent_return(s, oblique, oblique) / _coherent_return(s, front, front)
    assert ratio["wood"] > 0.1 and ratio["wood"] > 5 * ratio["metal"]  # wood -15 dB off normal, metal -36 dB (edges)


def test_facet_reflects_only_on_one_side():
    sa = build_arrays(Scene((board("b", (0.0, 1.0), 0.1, 0.0),), 0.1))
    front, back = np.array([[0.0, 0.0]]), np.array([[0.0, 2.0]])
    assert abs(scatter(sa, np.array([0]), front, front, LAM)[0]) > 0
    assert scatter(sa, np.array([0]), front, back, LAM)[0] == 0


def test_circle_glint_and_occlusion():
    sa = build_arrays(Scene((PointObject("h", "human", 0.0, 1.0), PointObject("c", "cylinder", 0.0, 3.0))))
    a, b = np.array([[0.0, 0.0]]), np.array([[0.0, 4.0]])
    amp, _ = leg_transmission(sa, a, b)
    assert amp[0] == 0.0  # the human blocks
    amp, _ = leg_transmission(sa, a, np.array([[0.0, 0.85]]), skip_circ_b=np.array([0]))
    assert amp[0] == 1.0  # its own glint leg is not blocked
    amp, _ = leg_transmission(sa, a, np.array([[1.0, 0.0]]))
    assert amp[0] == 1.0


def test_wall_slab_delay_matches_slab_formula():
    """A 25 cm brick wall: the excess one-way path is d (sqrt(eps - sin^2 t) - cos t) (the TTW range shift)."""
    wall = Polyline("w", "wall", ((-3.0, 1.0), (3.0, 1.0)), "brick", 2.5, thickness_m=0.25)
    sa = build_arrays(Scene((wall,)))
    eps = material("brick").eps_r
    for inc in (0.0, 20.0, 45.0):
        b = np.array([[np.tan(np.deg2rad(inc)) * 2.0, 2.0]])
        amp, extra = leg_transmission(sa, np.array([[0.0, 0.0]]), b)
        assert extra[0] == pytest.approx(0.25 * (np.sqrt(eps - np.sin(np.deg2rad(inc)) ** 2) - np.cos(np.deg2rad(inc))))
        assert extra[0] == pytest.approx(slab_excess_length(0.25, eps, inc))
        assert 0 < amp[0] < 1
    opaque = build_arrays(Scene((Polyline("w", "wall", ((-3.0, 1.0), (3.0, 1.0)), "brick", 2.5),)))
    assert leg_transmission(opaque, np.array([[0.0, 0.0]]), np.array([[0.0, 2.0]]))[0][0] == 0.0


def test_shapes_and_truth_validate():
    k = arc("sheet", (-0.13, 0.93), 1 / 3, 0.75, bulge=-1.0)
    v = np.asarray(k.points)
    assert v[:, 1].min() == pytest.approx(0.93, abs=1e-9)  # apex nearest the radars
    assert np.sum(np.linalg.norm(np.diff(v, axis=0), axis=1)) == pytest.approx(0.75, rel=1e-3)
    car = rectangle("car", (0.0, 0.0), (4.6, 1.8), 0.0, corner_m=0.4)
    scene = Scene((k, car, PointObject("h", "human", 1.0, 2.0),
                   PointObject("p", "pillar", 2.0, 2.0, radius=0.2, truth_kind="circle", role="reflector")))
    truth = scene.truth({"h": True})
    m = {"experiment": "x", "kind": "fmcw", "radars": [{"name": "r", "model": "ti-awr2243boost", "poses": [{"x": 0, "y": 0, "yaw_deg": 90}]}],
         "captures": [{"radar": "r", "pose": 0, "trial": "t0", "format": "ti-dca1000", "path": "a.bin"}],
         "truth": [{"trial": "t0", "objects": truth}]}
    parsed = parse_manifest(m)
    objs = {o.id: o for o in parsed.truth[0].objects}
    assert objs["h"].beyond_fov and objs["p"].kind == "circle" and objs["p"].radius == 0.2
    assert objs["car"].points[0] == objs["car"].points[-1]  # closed outline


def test_deterministic_roughness_and_bad_material():
    s = Scene((board("a", (0.0, 1.0), 0.5, 0.0, "wood"), board("b", (1.0, 1.0), 0.5, 0.0, "wood")))
    x, y = build_arrays(s, seed=1), build_arrays(s, seed=1)
    assert np.array_equal(x.psi, y.psi) and not np.array_equal(x.psi, build_arrays(s, seed=2).psi)
    only_b = build_arrays(s.without("a"), seed=1)
    assert np.array_equal(only_b.psi, x.psi[x.obj == 1])  # roughness keyed by object id
    with pytest.raises(KeyError, match="unknown material 'gold'; valid: "):
        build_arrays(Scene((board("a", (0.0, 1.0), 0.5, 0.0, "gold"),)))
