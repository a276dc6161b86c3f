"""``reproduce hydra``'s table rows: Fig. 17 (double-bounce-only and all orders kept apart) and the Fig. 12 split by geometry."""

from __future__ import annotations

import pytest

from radarflow.flows.reproduce import fig12_geometry_rows, fig17_rows


def test_fig17_rows_keep_double_and_triple_bounce_apart():
    keys = {"hydra-fig17-a": ("count", 1, 40.0), "hydra-fig17-b": ("count", 4, 40.0), "hydra-fig17-c": ("sweep", 4, 10.0)}
    rows = []
    for exp, d, t in (("hydra-fig17-a", 0.2, 0.1), ("hydra-fig17-b", 2.0, 0.5), ("hydra-fig17-c", 1.0, 0.3)):
        for trial in ("t0", "t1", "t2"):
            rows += [(exp, trial, "double-bounce", "human", d), (exp, trial, "triple-bounce", "human", t),
                     (exp, trial, "single-bounce", "human", 9.0)]
    rows.append(("hydra-fig12-setup1-s0", "t0", "double-bounce", "human", 5.0))  # not Fig. 17
    out = {r["quantity"]: r["value"] for r in fig17_rows(rows, keys)}
    assert out["fig17 median error (orders <= 2, as the paper), 1 reflectors"] == pytest.approx(0.2)
    assert out["fig17 median error (orders <= 2, as the paper), 4 reflectors"] == pytest.approx(2.0)
    assert out["fig17 median error (orders <= 3), 4 reflectors"] == pytest.approx(0.5)
    assert out["fig17 median error (orders <= 2, as the paper) reflectors 1 / 4"] == pytest.approx(0.1)
    assert out["fig17 median error (orders <= 3) reflectors 1 / 4"] == pytest.approx(0.2)
    assert out["fig17 median error (orders <= 2, as the paper), sweep +-10 deg"] == pytest.approx(1.0)
    assert not any("sweep +-10 / " in q for q in out)  # one sweep width: no ratio
    assert len(out) == 2 * (2 + 1 + 1)


def test_fig12_geometry_rows_split_by_where_the_human_stands():
    geometry = {("hydra-fig12-setup3-s0", "t0", "human"): (3, 30.0),    # in front
                ("hydra-fig12-setup3-s0", "t1", "human"): (3, -90.0),   # beside (endfire)
                ("hydra-fig12-setup3-s0", "t2", "human"): (3, 140.0),   # behind
                ("hydra-fig12-setup1-s0", "t0", "human"): (1, 60.0)}    # around the corner
    rows = [("hydra-fig12-setup3-s0", "t0", "single-bounce", "human", 2.0),
            ("hydra-fig12-setup3-s0", "t0", "double-bounce", "human", 0.2),
            ("hydra-fig12-setup3-s0", "t1", "double-bounce", "human", 2.5),
            ("hydra-fig12-setup3-s0", "t2", "triple-bounce", "human", 0.7),
            ("hydra-fig12-setup1-s0", "t0", "triple-bounce", "human", 0.4),
            ("hydra-fig12-setup1-s0", "t0", "baseline", "human", 9.0),        # not an order: left out
            ("hydra-fig12-setup3-s0", "t0", "double-bounce", "trashcan", 0.0)]  # not a beyond-FoV target
    out = {r["quantity"]: r["value"] for r in fig12_geometry_rows(rows, geometry)}
    assert out == {
        "fig12 setup 3, in front (n=1): median error, single-bounce": pytest.approx(2.0),
        "fig12 setup 3, in front (n=1): median error, double-bounce": pytest.approx(0.2),
        "fig12 setup 3, in front (n=1): found within 0.5 m, double-bounce": 1.0,
        "fig12 setup 3, beside (n=1): median error, double-bounce": pytest.approx(2.5),
        "fig12 setup 3, beside (n=1): found within 0.5 m, double-bounce": 0.0,
        "fig12 setup 3, behind (n=1): median error, triple-bounce": pytest.approx(0.7),
        "fig12 setup 3, behind (n=1): found within 0.5 m, triple-bounce": 0.0,
        "fig12 setup 1, around the corner (n=1): median error, triple-bounce": pytest.approx(0.4),
        "fig12 setup 1, around the corner (n=1): found within 0.5 m, triple-bounce": 1.0,
    }


def test_heldout_scenes_are_fixed_valid_and_beyond_the_fov(tmp_path):
    from radarflow.flows.reproduce import heldout_scenes
    from radarflow.ops.scenarios_hydra import _beyond, _scene_object
    from radarflow.ops.scene import Scene
    from radarflow.schemas.scene import parse_scene

    paths = heldout_scenes(tmp_path)
    assert [p.name for p in paths] == [f"heldout{k}.yaml" for k in range(6)]
    specs = [parse_scene(p.read_text(), str(p)) for p in paths]
    # the draw is fixed: scene 0's reflector and first human as recorded when the set was drawn
    r0, h0 = specs[0].objects[0], specs[0].trials["t0"][0]
    assert (r0.kind, r0.range_m, r0.azimuth_deg) == ("chair", 2.59, -0.2), f"scene 0 changed: {r0}"
    assert (h0.range_m, h0.azimuth_deg) == (2.39, -56.7), f"scene 0 changed: {h0}"
    assert [len(s.objects) for s in specs] == [1, 1, 2, 2, 3, 3]
    for spec in specs:
        assert len(spec.trials) == 8
        env = tuple(_scene_object(o, "o") for o in spec.objects)
        for objs in spec.trials.values():
            beyond = _beyond(Scene(env + tuple(_scene_object(o, "t") for o in objs)), [float(b) for b in spec.beams_deg])
            assert beyond["h"], f"{spec.experiment}: the human must stand outside every beam's main lobe"
    mtime = paths[0].stat().st_mtime_ns
    assert heldout_scenes(tmp_path)[0].stat().st_mtime_ns == mtime  # unchanged files are not rewritten


def test_heldout_rows_report_the_ratios_and_precision():
    from radarflow.flows.reproduce import heldout_rows

    errs = {"single-bounce": [2.0, 2.0, 3.0], "double-bounce": [1.0, 1.0, 0.4], "triple-bounce": [0.2, 0.2, 0.3]}
    prec = [("hydra-scene-s0-x", "t0", "double-bounce", None, 0.5), ("hydra-scene-s0-x", "t1", "double-bounce", None,
            float("nan"))]
    out = {r["quantity"]: r["value"] for r in heldout_rows(errs, prec)}
    assert out["held-out open rooms: median single / double"] == pytest.approx(2.0)
    assert out["held-out open rooms: median single / triple"] == pytest.approx(10.0)
    assert out["held-out open rooms (n=3): found within 0.5 m, triple-bounce"] == pytest.approx(1.0)
    assert out["held-out open rooms (n=3): found within 0.5 m, double-bounce"] == pytest.approx(1 / 3)
    assert out["held-out open rooms: precision@0.3 m, double-bounce"] == pytest.approx(0.5)
    assert "held-out open rooms: precision@0.3 m, triple-bounce" not in out
