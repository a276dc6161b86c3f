"""``radarflow simulate``: every FMCW scenario at a reduced size, manifests, and simulate -> write -> read round trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats import reader_for
from radarflow.flows.simulate import list_scenarios, simulate, write_capture
from radarflow.ops.fmcw_sim import FmcwChirp, RadarPose, simulate_radar, tdm_weights
from radarflow.ops.scenario_tools import chirp_kwargs
from radarflow.ops.scenarios import SimulatedCapture, load_all
from radarflow.ops.scenarios_hydra import beam_weights
from radarflow.ops.scene import PointObject, Scene, build_arrays
from radarflow.schemas.manifest import Capture, load_manifest

HYDRA_SMALL = {"frames": "1", "chirps": "2", "max_order": "1", "facet_m": "0.1"}
MULDAR_SMALL = {"frames": "2", "max_order": "1", "facet_m": "0.04"}
REDUCED = {
    "hydra-fig9": dict(HYDRA_SMALL, reflector="whiteboard", breathing_mm="5", frames="2"),
    "hydra-fig10": dict(HYDRA_SMALL, beams="-10,10", max_order="2", facet_m="0.2"),
    "hydra-fig11": dict(HYDRA_SMALL, max_order="3"),
    "hydra-fig12-setup1": dict(HYDRA_SMALL, grid_step_m="5"),
    "hydra-fig12-setup2": dict(HYDRA_SMALL, grid_step_m="5"),
    "hydra-fig12-setup3": dict(HYDRA_SMALL, grid_step_m="5"),
    "hydra-fig17": dict(HYDRA_SMALL, reflectors="2", positions="1", beam_step_deg="40"),
    "hydra-fig14": dict(HYDRA_SMALL, setup="d", reflector="whiteboard"),
    "muldar-planar": dict(MULDAR_SMALL, material="wood", angles="-45,45"),
    "muldar-curve": dict(MULDAR_SMALL, curvatures="-2"),
    "muldar-objects": dict(MULDAR_SMALL, poses="manual"),
    "muldar-corridor": dict(MULDAR_SMALL, facet_m="0.1"),
    "muldar-car": dict(MULDAR_SMALL, views="1", facet_m="0.1"),
}


def test_every_fmcw_scenario_of_spec_section_6_is_registered():
    names = {s.name for s in list_scenarios()}
    assert set(REDUCED) <= names
    for s in list_scenarios():
        if s.name in REDUCED:
            assert set(REDUCED[s.name]) <= set(s.options) | {"snr_db"}


def _read_all(manifest_path):
    m = load_manifest(manifest_path)
    out = {}
    for c in m.captures:
        r = reader_for(c.format)(c, manifest_path.parent, m.radars)
        for part in r.probe():
            out[(c.trial, part.radar)] = (part, r.read(part, 0, part.n_frame))
    return m, out


@pytest.mark.parametrize("name", sorted(REDUCED))
def test_scenario_simulates_writes_and_reads_back(name, tmp_path):
    """Reduced size: the manifest validates, truth is set, and the readers give back the simulator's baseband."""
    scenarios = load_all()
    exp = scenarios[name].fn(0, REDUCED[name])
    path = simulate(name, tmp_path / name, seed=0, overrides=REDUCED[name])
    m, parts = _read_all(path)
    assert m.experiment == name and m.truth
    roles = {o.role for t in m.truth for o in t.objects}
    assert "target" in roles
    by_trial = {c.trial: c for c in m.captures}
    for cap in exp.captures:
        entry = next(c for c in m.captures if c.path == cap.path)
        for key, arr in cap.arrays.items():
            radar = entry.radar if entry.radar else next(
                r.name for r in m.radars if f"radar_{r.name[-1]}" == key)
            part, got = parts[(entry.trial, radar)]
            assert got.shape == arr.shape
            # int16 rounding only (nothing clips at the simulated full scale)
            assert np.max(np.abs(got - arr)) <= 0.5 * np.sqrt(2) + 1e-3
            assert np.max(np.abs(arr)) < 32767
    if name.startswith("hydra"):
        for c in m.captures:
            assert c.options["beam_azimuth_deg"]
            part, _ = parts[(c.trial, "cascade")]
            assert np.allclose(part.beam_azimuth_deg, c.options["beam_azimuth_deg"])
            # the reader's SPEC weights are the ones the simulator transmitted with
            assert np.allclose(part.tx_weights, beam_weights(c.options["beam_azimuth_deg"]), atol=1e-6)
        if name == "hydra-fig9":
            h2 = next(o for o in m.truth[0].objects if o.id == "h2")
            assert h2.beyond_fov
        if name == "hydra-fig10":
            assert by_trial["bg"].background
    else:
        for c in m.captures:
            n = len(m.radars)
            assert np.shape(c.options["rx_start_offsets_hz"]) == (n, n)


def test_dca1000_tdm_round_trip(tmp_path):
    """A TDM-MIMO AWR1843BOOST capture through write_dca1000 and the ti-dca1000 reader."""
    chirp = FmcwChirp(77e9, 60e12, 10e6, 128, 6e-6, 7e-6, 30e-6)
    radar = RadarPose("ti-awr1843boost", 0.0, 0.0, 90.0)
    sa = build_arrays(Scene((PointObject("h", "human", 0.3, 2.0), PointObject("c", "cylinder", -0.8, 3.0))))
    cap = simulate_radar(sa, radar, chirp, tdm_weights(3, [0, 2]), n_frames=3, n_chirps=4,
                         rng=np.random.default_rng(1), max_order=2)
    sim = SimulatedCapture("ti-dca1000", "raw/cap", {"iq": cap.iq},
                           {"chirp": chirp_kwargs(chirp), "model": "ti-awr1843boost", "tx_order": [0, 2]})
    write_capture(sim, tmp_path)
    entry = Capture(radar="r", pose=0, trial="t000", format="ti-dca1000", path="raw/cap_Raw_0.bin")
    radars = [type("R", (), {"name": "r", "model": "ti-awr1843boost"})()]
    reader = reader_for("ti-dca1000")(entry, tmp_path, radars)
    part = reader.probe()[0]
    got = reader.read(part, 0, part.n_frame)
    assert got.shape == cap.iq.shape
    assert np.max(np.abs(got - cap.iq)) <= 0.5 * np.sqrt(2) + 1e-3
    assert np.allclose(part.tx_weights[:, [0, 2]], np.eye(2))


def test_simulate_is_deterministic_and_atomic(tmp_path):
    ov = REDUCED["hydra-fig11"]
    a = simulate("hydra-fig11", tmp_path / "a", seed=3, overrides=ov)
    b = simulate("hydra-fig11", tmp_path / "b", seed=3, overrides=ov)
    c = simulate("hydra-fig11", tmp_path / "c", seed=4, overrides=ov)
    def data(p):
        return (p.parent / "raw" / "t000" / "master_0000_data.bin").read_bytes()

    assert data(a) == data(b) != data(c)
    assert a.read_text() == b.read_text()
    assert not list((tmp_path / "a").glob(".experiment-*"))
    assert yaml.safe_load(a.read_text())["truth"][0]["objects"][0]["id"] == "c1"


def test_simulate_rejects_bad_names(tmp_path):
    with pytest.raises(ValueError, match="unknown scenario 'hydra-fig99'; valid: .*hydra-fig9"):
        simulate("hydra-fig99", tmp_path)
    with pytest.raises(ValueError, match="has no option 'colour'; valid: "):
        simulate("hydra-fig9", tmp_path, overrides={"colour": "red"})
    with pytest.raises(ValueError, match="--set material='gold': valid values are metal, plastic"):
        simulate("muldar-planar", tmp_path, overrides={"material": "gold"})
    with pytest.raises(ValueError, match="--set frames='many': expected an integer"):
        simulate("hydra-fig9", tmp_path, overrides={"frames": "many"})
    assert not (tmp_path / "experiment.yaml").exists()


# ----------------------------------------------------------------------------- scene files (hydra-scene)
FIG11_SCENE = """
experiment: hydra-fig11
beams_deg: [0]
trials:
  t000:
    - {id: c1, kind: cylinder, range_m: 2.0, azimuth_deg: 0}
    - {id: c2, kind: cylinder, range_m: 2.0, azimuth_deg: -40}
    - {id: c3, kind: cylinder, range_m: 1.5, azimuth_deg: 150}
"""


def test_scene_file_writes_what_the_builtin_scenario_writes(tmp_path):
    """Fig. 11 written as a scene file gives the built-in scenario's raw bytes and truth (same seed and options)."""
    (tmp_path / "fig11.yaml").write_text(FIG11_SCENE)
    ov = REDUCED["hydra-fig11"]
    a = simulate("hydra-fig11", tmp_path / "a", seed=2, overrides=ov)
    b = simulate("hydra-scene", tmp_path / "b", seed=2, overrides={**ov, "scene": str(tmp_path / "fig11.yaml")})
    def files(p):
        return {f.relative_to(p.parent): f.read_bytes() for f in sorted((p.parent / "raw").rglob("*")) if f.is_file()}

    fa = files(a)
    assert len(fa) >= 4 and fa == files(b)  # every chip's data and idx files
    ma, mb = yaml.safe_load(a.read_text()), yaml.safe_load(b.read_text())
    assert ma["truth"] == mb["truth"] and ma["captures"] == mb["captures"]
    assert [o["id"] for o in mb["truth"][0]["objects"] if o.get("beyond_fov")] == ["c2", "c3"]


def test_scene_file_room_background_and_options(tmp_path):
    """The example file: the room in every trial, a background trial, beams from 'start:stop:step'."""
    text = (Path(__file__).parents[2] / "docs" / "scenes" / "around-corner.yaml").read_text()
    (tmp_path / "s.yaml").write_text(text.replace("beams_deg: [0]", "beams_deg: '-10:10:10'"))
    path = simulate("hydra-scene", tmp_path / "out", overrides={**HYDRA_SMALL, "scene": str(tmp_path / "s.yaml")})
    m = load_manifest(path)
    assert m.experiment == "around-corner"
    assert [c.trial for c in m.captures] == ["beside", "corner", "behind", "bg"]
    assert [c.background for c in m.captures] == [False, False, False, True]
    assert all(c.options["beam_azimuth_deg"] == [-10.0, 0.0, 10.0] for c in m.captures)
    for t in m.truth:
        ids = {o.id: o for o in t.objects}
        assert set(ids) == {"c1", "wall", "human"} and ids["wall"].material == "drywall"
        assert ids["human"].beyond_fov and not ids["c1"].beyond_fov
    behind = next(t for t in m.truth if t.trial == "behind")
    h = next(o for o in behind.objects if o.id == "human")
    assert (h.x, h.y) == pytest.approx((-0.75, -1.299), abs=1e-3)


def test_second_example_scene_sweeps_seven_beams_with_every_person_beyond_the_sector(tmp_path):
    """``docs/scenes/office-sweep.yaml`` is what its comments and docs/scenes.md say: 7 beams, a background
    trial, two people in trial ``two``, every person outside every beam's main lobe, the reflectors inside."""
    scene = Path(__file__).parents[2] / "docs" / "scenes" / "office-sweep.yaml"
    m = load_manifest(simulate("hydra-scene", tmp_path / "out", overrides={**HYDRA_SMALL, "scene": str(scene)}))
    assert m.experiment == "office-sweep"
    assert [c.trial for c in m.captures] == ["left", "right", "two", "near", "bg"]
    assert all(c.options["beam_azimuth_deg"] == [-15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0] for c in m.captures)
    people = {t.trial: [o for o in t.objects if o.kind == "human"] for t in m.truth}
    assert [len(people[t]) for t in ("left", "right", "two", "near")] == [1, 1, 2, 1]
    assert all(o.beyond_fov for ps in people.values() for o in ps)
    assert not any(o.beyond_fov for t in m.truth for o in t.objects if o.id in ("can", "pole"))


@pytest.mark.parametrize("body, message", [
    ("trials: {t000: [{id: h, kind: human, x: 1, y: 2, material: gold}]}",
     r"s.yaml: trials.t000\[0\].material: 'gold' is not a simulator material; valid: brick, "),
    ("trials: {t000: [{id: h, kind: robot, x: 1, y: 2}]}", r"s.yaml: trials.t000\[0\].kind: 'robot' is not a simulator kind"),
    ("trials: {t000: [{id: h, kind: human, x: 1}]}", r"s.yaml: trials.t000\[0\]: x and y go together"),
    ("trials: {t000: [{id: h, kind: human, x: 1, y: 1, range_m: 2, azimuth_deg: 3}]}", "not both"),
    ("trials: {t000: [{id: w, kind: wall, points: [[0, 1]]}]}", "needs points: at least 2"),
    ("trials: {t000: [{id: h, kind: human, x: 1, y: 2, beyond_fov: true}]}", r"trials.t000\[0\].beyond_fov: Extra inputs"),
    ("beams_deg: [120]\ntrials: {t000: [{id: h, kind: human, x: 1, y: 2}]}", r"beam 120.0 deg lies outside"),
    ("objects: [{id: h, kind: human, x: 0, y: 1}]\ntrials: {t000: [{id: h, kind: human, x: 1, y: 2}]}",
     "object id 'h' is used twice"),
    ("trials: {bg: [{id: h, kind: human, x: 1, y: 2}]}", "'bg' is the background capture's"),
    ("trials: {t000: [{id: w, kind: wall, points: [[0, 1], [1, 1]], role: clutter}]}", "no object with role target"),
    ("trials: {}", "trials: Dictionary should have at least 1 item"),
    ("trials: [", "s.yaml: not valid YAML"),
    ("- 1", "expected a mapping with 'trials'"),
    ("beams_deg: '10:-10:5'\ntrials: {t000: [{id: h, kind: human, x: 1, y: 2}]}", "s.yaml: beams_deg: gives no values \\(got '10:-10:5'\\)"),
])
def test_scene_file_errors_name_the_file_and_field(tmp_path, body, message):
    (tmp_path / "s.yaml").write_text(body)
    with pytest.raises(ValueError, match=message) as e:
        simulate("hydra-scene", tmp_path / "out", overrides={"scene": str(tmp_path / "s.yaml")})
    assert "\n" not in str(e.value)
    assert not (tmp_path / "out").exists()


def test_scene_file_missing_or_not_given(tmp_path):
    with pytest.raises(ValueError, match=r"--set scene='nope.yaml': cannot read the file \(No such file"):
        simulate("hydra-scene", tmp_path / "out", overrides={"scene": "nope.yaml"})
    with pytest.raises(ValueError, match="needs --set scene=FILE.yaml"):
        simulate("hydra-scene", tmp_path / "out")


def test_sweep_cache_key_follows_the_scene_file_content(tmp_path):
    from radarflow.flows.sweeps import ExperimentRef, scenario_experiment_name

    f = tmp_path / "s.yaml"
    f.write_text(FIG11_SCENE)
    ref = ExperimentRef(scenario="hydra-scene", set={"scene": str(f)})
    first = scenario_experiment_name(ref, 0)
    assert scenario_experiment_name(ref, 0) == first
    f.write_text(FIG11_SCENE.replace("1.5, azimuth_deg: 150", "1.6, azimuth_deg: 150"))
    assert scenario_experiment_name(ref, 0) != first
    builtin = ExperimentRef(scenario="hydra-fig11", set={"frames": "1"})
    assert scenario_experiment_name(builtin, 0).startswith("hydra-fig11-s0-")


def test_fig12_background_option_adds_the_empty_scene_as_background_trial():
    """``--set background=true`` adds the empty scene as trial ``bg`` (no human, no truth), marked background."""
    fn = load_all()["hydra-fig12-setup2"].fn
    plain = fn(0, dict(HYDRA_SMALL, grid_step_m="5"))
    with_bg = fn(0, dict(HYDRA_SMALL, grid_step_m="5", background="true"))
    trials = [c["trial"] for c in with_bg.manifest["captures"]]
    assert trials == [c["trial"] for c in plain.manifest["captures"]] + ["bg"]
    assert [c.get("background", False) for c in with_bg.manifest["captures"]] == [False] * (len(trials) - 1) + [True]
    assert "bg" not in {t["trial"] for t in with_bg.manifest["truth"]}
    bg, first = with_bg.captures[-1].arrays["iq"], with_bg.captures[0].arrays["iq"]
    assert bg.shape == first.shape and not np.allclose(bg, first)  # the human's echo is what differs
    with pytest.raises(ValueError, match="--set background='yes': valid values are true, false"):
        fn(0, dict(HYDRA_SMALL, grid_step_m="5", background="yes"))


def test_tdm_option_writes_cascade_mimo_files_and_marks_beyond_fov_by_line_of_sight(tmp_path):
    """``--set tx=tdm``: the cascade fires TX4..TX12 one at a time (the reader gives one TX per configuration,
    no beams), and with no beam a target is beyond the FoV only when it stands behind the array plane or an
    opaque object blocks its leg to the radar."""
    text = (Path(__file__).parents[2] / "docs" / "scenes" / "around-corner.yaml").read_text()
    (tmp_path / "s.yaml").write_text(text)
    path = simulate("hydra-scene", tmp_path / "out", overrides={**HYDRA_SMALL, "tx": "tdm", "scene": str(tmp_path / "s.yaml")})
    m, parts = _read_all(path)
    assert all(c.options == {} for c in m.captures)
    part, iq = parts[("beside", "cascade")]
    assert np.allclose(part.tx_weights, np.eye(12)[3:])  # TX4..TX12 in turn, unit weights
    assert iq.shape[:2] == (9, 1) and np.abs(iq).max() > 0  # (tx_config, frame, ...)
    beyond = {t.trial: next(o for o in t.objects if o.id == "human").beyond_fov for t in m.truth}
    assert beyond == {"beside": False, "corner": True, "behind": True}  # drywall without thickness is opaque
    with pytest.raises(ValueError, match="--set tx='mimo': valid values are beams, tdm"):
        load_all()["hydra-fig11"].fn(0, dict(HYDRA_SMALL, tx="mimo"))
