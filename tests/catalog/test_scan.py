from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import ChirpParams, FormatError
from radarflow.catalog.formats.muldar import write_muldar
from radarflow.catalog.formats.xethru import write_xethru_baseband_iq, write_xethru_datafloat
from radarflow.catalog.scan import FILL_ME, draft_manifest
from radarflow.schemas.manifest import ManifestError, load_manifest

CHIRP = ChirpParams(77.01e9, 38.816929e12, 2.15e6, 7e-6, 50e-6, 128.5e-6, 0.01)


def fill(text: str, values: dict[str, str]) -> str:
    """Replace each ``FILL_ME  # FILL_ME <path>: ...`` by ``values[path]``."""

    def sub(m: re.Match) -> str:
        return f"{values[m.group(1)]}  # filled {m.group(1)}"

    out = re.sub(r"FILL_ME  # FILL_ME (\S+): .*", sub, text)
    assert not re.search(r"(:|-) FILL_ME", out)
    return out


def _probe_all(manifest_path: Path):
    m = load_manifest(manifest_path)
    parts = []
    for cap in m.captures:
        parts += reader_for(cap.format)(cap, manifest_path.parent, m.radars).probe()
    return m, parts


def _muldar(folder: Path, poses, n_frame=2, seed=0):
    rng = np.random.default_rng(seed)
    iq = {i: rng.integers(-100, 100, (6, n_frame, 1, 4, 256)) + 0j for i in range(3)}
    write_muldar(folder, iq, chirp=CHIRP, poses=poses, names=["Middle", "left", "right"])


def test_muldar_tree_drafts_a_manifest_that_loads_and_probes(tmp_path):
    root = tmp_path / "MulDar Table"
    poses_a = [(0.7285, 0.3531, 135.3847), (0.0, 0.0, 90.0), (-0.6939, 0.2795, 44.5802)]
    poses_b = [(0.7368, 0.4863, 155.6009), (0.0, 0.0, 90.0), (-0.7520, 0.1989, 38.5609)]
    _muldar(root / "adcData" / "metal" / "20251118_165138", poses_a)
    _muldar(root / "adcData" / "metal" / "20251118_170001", poses_a, n_frame=3)
    _muldar(root / "adcData" / "wood" / "20251119_101010", poses_b)
    text, gaps = draft_manifest(root)
    assert gaps == []  # configs.yml holds everything a MulDar manifest needs
    data = yaml.safe_load(text)
    assert data["experiment"] == "muldar-table" and data["kind"] == "fmcw"
    assert [r["name"] for r in data["radars"]] == ["middle", "left", "right"]
    assert data["radars"][0]["poses"] == [
        {"x": 0.7285, "y": 0.3531, "yaw_deg": 135.3847},
        {"x": 0.7368, "y": 0.4863, "yaw_deg": 155.6009},
    ]
    assert [c["pose"] for c in data["captures"]] == [0, 0, 1]
    assert [c["trial"] for c in data["captures"]] == [
        "metal-20251118_165138",
        "metal-20251118_170001",
        "wood-20251119_101010",
    ]
    assert "outside the AWR2243 band" in text  # the 77.01 GHz quirk is pointed out
    (root / "experiment.yaml").write_text(text)
    m, parts = _probe_all(root / "experiment.yaml")
    assert [p.n_frame for p in parts] == [2] * 3 + [3] * 3 + [2] * 3
    assert parts[8].pose == dict(zip(("x", "y", "yaw_deg"), poses_b[2]))


def test_xethru_folder_gaps_filled_then_loads_and_probes(tmp_path):
    root = tmp_path / "x4-lab"
    rng = np.random.default_rng(1)
    frames = rng.standard_normal((5, 16)) + 1j * rng.standard_normal((5, 16))
    write_xethru_datafloat(
        root / "xethru_recording_20190614_141837" / "xethru_datafloat_20190614_141837.dat",
        frames,
        frame_counter=np.array([3, 4, 6, 7, 9]),
    )
    write_xethru_datafloat(
        root / "session2" / "xethru_datafloat_20190615_090000.dat", frames, frame_counter=np.arange(5)
    )
    write_xethru_baseband_iq(
        root / "session2" / "xethru_baseband_iq_20190615_090000.dat",
        frames,
        frame_counter=np.arange(10, 15),
        fps_hz=20.0,
        range_offset_m=0.3,
        bin_length_m=0.0514,
        carrier_hz=7.29e9,
    )
    text, gaps = draft_manifest(root)
    paths = [g.split(":")[0] for g in gaps]
    assert paths == ["radars[0].poses[0]", "captures[1].options.fps", "captures[2].options.fps"]
    assert text.count(FILL_ME + "  # FILL_ME") == len(gaps)
    assert "5 frames x 16 bins, frame counter 3..9, 2 dropped" in text
    assert "# NOTE: every X4 capture is drafted at pose 0 in a trial of its own: MPL localises from several" in text
    with pytest.raises(ManifestError, match=r"radars\[0\]\.poses\[0\]"):
        (root / "experiment.yaml").write_text(text)
        load_manifest(root / "experiment.yaml")
    filled = fill(
        text,
        {
            "radars[0].poses[0]": "{x: 0.0, y: 0.0, yaw_deg: 90.0}",
            "captures[1].options.fps": "17",
            "captures[2].options.fps": "17",
        },
    )
    (root / "experiment.yaml").write_text(filled)
    m, parts = _probe_all(root / "experiment.yaml")
    assert m.kind == "uwb" and [c.format for c in m.captures] == [
        "xethru-baseband-iq",
        "xethru-datafloat",
        "xethru-datafloat",
    ]
    assert [c.trial for c in m.captures] == [
        "session2-20190615_090000",
        "session2-20190615_090000-2",
        "20190614_141837",
    ]
    assert [p.fps_hz for p in parts] == [20.0, 17.0, 17.0]  # the baseband-iq frame rate came from its sidecar
    assert parts[2].n_slow_time == 7 and parts[2].stats["dropped_frames"] == 2


def test_ti_recordings_are_detected_with_gaps(tmp_path):
    root = tmp_path / "ti"
    (root / "run1").mkdir(parents=True)
    (root / "run1" / "adc_Raw_0.bin").write_bytes(b"\0" * 64)
    (root / "run1" / "adc_Raw_1.bin").write_bytes(b"\0" * 64)
    (root / "run1" / "adc.setup.json").write_text(json.dumps({"mmWaveDevice": "awr1843"}))
    (root / "run1" / "adc.mmwave.json").write_text("{}")
    (root / "run2").mkdir()
    (root / "run2" / "bg_Raw_0.bin").write_bytes(b"\0" * 64)
    (root / "casc" / "t1").mkdir(parents=True)
    (root / "casc" / "t1" / "master_0000_data.bin").write_bytes(b"")
    text, gaps = draft_manifest(root)
    data = yaml.safe_load(text)
    assert [(r["name"], r["model"]) for r in data["radars"]] == [
        ("cascade", "ti-awr2243-cascade"),
        ("radar", "ti-awr1843boost"),
    ]
    assert [(c["format"], c["path"]) for c in data["captures"]] == [
        ("ti-cascade", "casc/t1"),
        ("ti-dca1000", "run1/adc_Raw_0.bin"),
        ("ti-dca1000", "run2/bg_Raw_0.bin"),
    ]
    assert [g.split(":")[0] for g in gaps] == [
        "radars[0].poses[0]",
        "radars[1].poses[0]",
        "captures[2].options.mmwave_json",
    ]
    filled = fill(
        text,
        {
            "radars[0].poses[0]": "{x: 0, y: 0, yaw_deg: 90}",
            "radars[1].poses[0]": "{x: 1, y: 0, yaw_deg: 90}",
            "captures[2].options.mmwave_json": "run1/adc.mmwave.json",
        },
    )
    (root / "experiment.yaml").write_text(filled)
    assert len(load_manifest(root / "experiment.yaml").captures) == 3


def test_mixed_kinds_and_empty_folders(tmp_path):
    with pytest.raises(FormatError, match="no recordings found"):
        draft_manifest(tmp_path)
    _muldar(tmp_path / "rec", [(0, 0, 90)] * 3)
    write_xethru_datafloat(tmp_path / "xethru_datafloat_1.dat", np.ones((2, 4)), frame_counter=np.arange(2))
    text, _ = draft_manifest(tmp_path)
    assert yaml.safe_load(text)["kind"] == "fmcw"  # 1 MulDar and 1 X4 recording: a tie goes to MulDar
    assert (
        "# NOTE: skipped xethru_datafloat_1.dat (xethru-datafloat): a manifest holds one kind: this is a XeThru X4 "
        "datafloat (uwb) recording; move it into a folder of its own and run `radarflow manifest init` on that folder"
    ) in text


def test_real_x4_recording_drafts_and_ingests_on_the_counter_grid(tmp_path, real_x4_file):
    """The real X4 file: manifest init, fill pose and fps: 17, ingest, read back through open_experiment."""
    from radarflow.catalog.store import Store, open_experiment

    root = tmp_path / "x4-real"
    root.mkdir()
    shutil.copy(real_x4_file, root / real_x4_file.name)
    text, gaps = draft_manifest(root)
    assert "9128 frames x 180 bins, frame counter 290..9805, 388 dropped" in text
    filled = fill(text, {"radars[0].poses[0]": "{x: 0.0, y: 0.0, yaw_deg: 90.0}", "captures[0].options.fps": "17"})
    (root / "experiment.yaml").write_text(filled)
    report = Store(tmp_path / "store").ingest(root / "experiment.yaml")
    assert len(report.written) == 1
    ds = open_experiment("x4-real", store=tmp_path / "store")
    iq = ds.iq.values[0, 0, 0, 0]
    valid = ds.frame_valid.values[0, 0, 0, 0]
    assert iq.shape == (9516, 180) and valid.sum() == 9128
    assert np.isnan(iq[~valid]).all() and np.isfinite(iq[valid]).all()
    counter = ds.frame_counter.values[0, 0, 0, 0]
    assert counter[0] == 290 and counter[-1] == 9805 and (counter == -1).sum() == 388
    assert float(ds.fps_hz.values[0]) == 17.0 and ds.slow_time.values[17] == pytest.approx(1.0)
    assert float(ds.range_offset_m.values.ravel()[0]) == 0.18 and float(ds.bin_length_m.values[0]) == 0.0514


def test_muldar_draft_ingests_and_reads_back_exactly(tmp_path):
    from radarflow.catalog.store import Store, open_experiment

    root = tmp_path / "md"
    rng = np.random.default_rng(7)
    iq = {
        i: rng.integers(-900, 900, (6, 2, 1, 4, 256)) + 1j * rng.integers(-900, 900, (6, 2, 1, 4, 256))
        for i in range(3)
    }
    write_muldar(
        root / "adcData" / "metal" / "20251118_165138",
        iq,
        chirp=CHIRP,
        poses=[(0.7, 0.3, 135.0), (0.0, 0.0, 90.0), (-0.7, 0.3, 45.0)],
    )
    text, gaps = draft_manifest(root)
    assert gaps == []
    (root / "experiment.yaml").write_text(text)
    Store(tmp_path / "store").ingest(root / "experiment.yaml")
    ds = open_experiment("md", store=tmp_path / "store")
    assert ds.radar.values.tolist() == ["radar0", "radar1", "radar2"]
    assert ds.tx_config_radar.values.tolist() == [0, 0, 1, 1, 2, 2]
    for k in range(3):
        np.testing.assert_array_equal(ds.iq.values[k, 0, 0, 0], iq[k].astype(np.complex64))
    np.testing.assert_array_equal(ds.pose_xy.values[:, 0], [[0.7, 0.3], [0.0, 0.0], [-0.7, 0.3]])


def test_a_beamforming_cascade_capture_gets_a_gap_for_its_beam_angles(tmp_path):
    """The cascade files hold the steering bursts but not the phase-shifter angles: the draft asks for
    them (one FILL_ME), a TDM capture gets none, and the filled manifest probes."""
    from radarflow.catalog.formats.cascade import write_cascade

    chirp = ChirpParams(77e9, 30e12, 10e6, 6e-6, 100e-6, 60e-6, 0.04)
    rng = np.random.default_rng(3)
    root = tmp_path / "casc"
    iq = rng.integers(-50, 50, (3, 2, 1, 16, 8)) + 0j
    write_cascade(root / "bf", iq, chirp=chirp, mode="beamforming", beam_azimuth_deg=[-20.0, 0.0, 20.0])
    write_cascade(root / "tdm", iq, chirp=chirp)
    text, gaps = draft_manifest(root)
    data = yaml.safe_load(text)
    assert [c["path"] for c in data["captures"]] == ["bf", "tdm"]
    assert [g.split(":")[0] for g in gaps] == ["radars[0].poses[0]", "captures[0].options.beam_azimuth_deg"]
    assert "the 3 steering angles in degrees, one per burst" in gaps[1]
    filled = fill(text, {"radars[0].poses[0]": "{x: 0, y: 0, yaw_deg: 90}",
                         "captures[0].options.beam_azimuth_deg": "[-20.0, 0.0, 20.0]"})
    (root / "experiment.yaml").write_text(filled)
    m, parts = _probe_all(root / "experiment.yaml")
    assert list(parts[0].beam_azimuth_deg) == [-20.0, 0.0, 20.0] and parts[1].beam_azimuth_deg is None


def _x4(path: Path, n_bins: int = 16, counters=range(5), iq: bool = False) -> None:
    rng = np.random.default_rng(len(str(path)))
    frames = rng.standard_normal((len(counters), n_bins)) + 1j * rng.standard_normal((len(counters), n_bins))
    if iq:
        write_xethru_baseband_iq(path, frames, frame_counter=np.asarray(counters), fps_hz=17.0, range_offset_m=0.18,
                                 bin_length_m=0.0514, carrier_hz=7.29e9)
    else:
        write_xethru_datafloat(path, frames, frame_counter=np.asarray(counters))


def test_a_folder_mixing_x4_and_muldar_drafts_the_larger_group_and_says_where_to_draft_the_rest(tmp_path):
    """Review: X4 files were skipped because a MulDar capture was present, MulDar for being fmcw: nothing drafted."""
    _muldar(tmp_path / "adcData" / "metal" / "20251118_165138", [(0, 0, 90)] * 3)
    for stamp in ("20240101_120000", "20240101_121000"):
        _x4(tmp_path / "x4" / f"xethru_recording_{stamp}" / f"xethru_datafloat_{stamp}.dat")
    text, _ = draft_manifest(tmp_path)
    data = yaml.safe_load(text)
    assert data["kind"] == "uwb" and [c["format"] for c in data["captures"]] == ["xethru-datafloat"] * 2
    assert "# NOTE: drafted the 2 XeThru X4 (uwb) recording(s), the most of any group here" in text
    assert (
        "# NOTE: skipped adcData/metal/20251118_165138 (muldar): a manifest holds one kind: this is a MulDar (fmcw) "
        f"recording; run `radarflow manifest init {tmp_path / 'adcData'}` for it"
    ) in text
    assert "covers every manifest radar" not in text


def test_muldar_and_dca1000_recordings_need_manifests_of_their_own(tmp_path):
    _muldar(tmp_path / "md" / "20251118_165138", [(0, 0, 90)] * 3)
    (tmp_path / "ti").mkdir()
    (tmp_path / "ti" / "adc_Raw_0.bin").write_bytes(b"\0" * 64)
    text, _ = draft_manifest(tmp_path)
    assert [c["format"] for c in yaml.safe_load(text)["captures"]] == ["muldar"]
    assert (
        "# NOTE: skipped ti/adc_Raw_0.bin (ti-dca1000): a MulDar capture covers every manifest radar, so MulDar and "
        "other FMCW recordings need manifests of their own: this is a TI DCA1000 (fmcw) recording; "
        f"run `radarflow manifest init {tmp_path / 'ti'}` for it"
    ) in text


def test_a_random_bin_without_mmwave_studio_files_is_not_claimed_as_a_dca1000_capture(tmp_path):
    """Review: 24 576 random bytes named random.bin were drafted as ti-dca1000 (and outvoted the X4 file)."""
    (tmp_path / "random.bin").write_bytes(np.random.default_rng(0).bytes(24576))
    with pytest.raises(FormatError, match=r"no recordings found .*skipped random\.bin: no mmWave Studio"):
        draft_manifest(tmp_path)
    _x4(tmp_path / "xethru_datafloat_20240101_120000.dat")
    text, _ = draft_manifest(tmp_path)
    data = yaml.safe_load(text)
    assert data["kind"] == "uwb" and [c["path"] for c in data["captures"]] == ["xethru_datafloat_20240101_120000.dat"]
    assert (
        "# NOTE: skipped random.bin: no mmWave Studio .mmwave.json/.setup.json next to it and no DCA1000 packet "
        "header, so it cannot be told from any other binary file; if it is a DCA1000 capture, give the capture by "
        "hand (format: ti-dca1000, options.mmwave_json)"
    ) in text
    (tmp_path / "random.mmwave.json").write_text("{}")  # with its mmWave Studio file it is a capture again
    assert "ti-dca1000" in [c["format"] for c in yaml.safe_load(draft_manifest(tmp_path)[0])["captures"]]


def test_muldar_recordings_with_another_radar_layout_than_most_are_the_ones_skipped(tmp_path):
    """Review: the alphabetically first recording (a two-radar car run) set the layout and three table runs were skipped."""
    rng = np.random.default_rng(0)
    iq = {i: rng.integers(-100, 100, (6, 2, 1, 4, 256)) + 0j for i in (0, 2)}
    write_muldar(tmp_path / "adcData" / "car" / "0_left_side_0" / "20251203_103626", iq, chirp=CHIRP,
                 poses=[(0, 0, 90), (1, 0, 90)])
    for stamp in ("20251118_165138", "20251118_170001", "20251118_171002"):
        _muldar(tmp_path / "adcData" / "metal" / stamp, [(0, 0, 90)] * 3)
    text, _ = draft_manifest(tmp_path)
    data = yaml.safe_load(text)
    assert len(data["radars"]) == 3
    assert [c["path"] for c in data["captures"]] == [f"adcData/metal/2025111{k}" for k in
                                                     ("8_165138", "8_170001", "8_171002")]
    assert (
        "# NOTE: skipped adcData/car/0_left_side_0/20251203_103626 (muldar): it activates radar idx [0, 2], unlike "
        "the idx [0, 1, 2] of the 3 drafted MulDar recording(s); a MulDar capture covers every manifest radar, so "
        f"draft it as its own experiment; run `radarflow manifest init {tmp_path / 'adcData' / 'car'}` for it"
    ) in text


def test_a_muldar_recording_missing_a_radar_file_is_skipped_and_the_cli_says_so(tmp_path):
    """Verification round: a recording whose radar_1.bin is missing was drafted without a word (ingest then failed),
    and the skip notes were only in the YAML."""
    from typer.testing import CliRunner

    from radarflow.cli.main import app

    for stamp in ("20251118_165138", "20251118_170001"):
        _muldar(tmp_path / "adcData" / "metal" / stamp, [(0, 0, 90)] * 3)
    (tmp_path / "adcData" / "metal" / "20251118_170001" / "radar_1.bin").unlink()
    text, _ = draft_manifest(tmp_path)
    assert [c["path"] for c in yaml.safe_load(text)["captures"]] == ["adcData/metal/20251118_165138"]
    note = ("skipped adcData/metal/20251118_170001: configs.yml activates radar_1.bin, which the folder does not hold; "
            "copy the file(s) in, or draft this recording by hand")
    assert f"# NOTE: {note}" in text
    r = CliRunner().invoke(app, ["manifest", "init", str(tmp_path), "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["skipped"] == [note]
    r = CliRunner().invoke(app, ["manifest", "init", str(tmp_path), "--force"])
    assert r.exit_code == 0 and "1 file(s) or recording(s) left out of the draft" in r.stdout and note in r.stdout


def test_x4_parts_and_formats_of_one_session_get_a_note_and_another_bin_count_is_skipped(tmp_path):
    """Review: a split recording and a datafloat + baseband-iq pair became unrelated trials without a word, and a
    150-bin recording was drafted next to 180-bin ones (ingest refuses the mix)."""
    rec = tmp_path / "xethru_recording_20240101_123000"
    _x4(rec / "xethru_datafloat_20240101_123000.dat", 180, range(0, 20))
    _x4(rec / "xethru_datafloat_20240101_123500.dat", 180, range(120, 140))
    pair = tmp_path / "xethru_recording_20240101_122000"
    _x4(pair / "xethru_baseband_iq_20240101_122000.dat", 180, range(5), iq=True)
    _x4(pair / "xethru_datafloat_20240101_122000.dat", 180, range(5))
    _x4(tmp_path / "xethru_recording_20240101_124000" / "xethru_datafloat_20240101_124000.dat", 150)
    text, gaps = draft_manifest(tmp_path)
    data = yaml.safe_load(text)
    assert [c["path"].split("/")[-1] for c in data["captures"]] == [
        "xethru_baseband_iq_20240101_122000.dat",
        "xethru_datafloat_20240101_122000.dat",
        "xethru_datafloat_20240101_123000.dat",
        "xethru_datafloat_20240101_123500.dat",
    ]
    assert (
        "# NOTE: xethru_baseband_iq_20240101_122000.dat (xethru-baseband-iq, frame counter 0..4), "
        "xethru_datafloat_20240101_122000.dat (xethru-datafloat, frame counter 0..4) in "
        "xethru_recording_20240101_122000 look like 2 formats of one X4 session (20240101_122000), drafted as trials "
        "20240101_122000, 20240101_122000-2: they likely hold the same frames, so keep one of these captures unless "
        "you want both"
    ) in text
    assert (
        "# NOTE: xethru_datafloat_20240101_123000.dat (xethru-datafloat, frame counter 0..19), "
        "xethru_datafloat_20240101_123500.dat (xethru-datafloat, frame counter 120..139) in "
        "xethru_recording_20240101_123000 look like consecutive parts of one X4 session (20240101_123000), drafted as "
        "trials 20240101_123000, 20240101_123000-20240101_123500 because a capture reads one file; for one trial, "
        "concatenate the files in this order into one (each record keeps its frame counter, so the gap between the "
        "parts becomes dropped frames) and make that file the capture's path"
    ) in text
    assert text.count("(see the NOTE at the top)") == 4
    assert (
        "# NOTE: skipped xethru_recording_20240101_124000/xethru_datafloat_20240101_124000.dat (xethru-datafloat): "
        "150 range bins of 0.0514 m at 7.29e+09 Hz, unlike the 180 range bins of 0.0514 m at 7.29e+09 Hz of the 4 "
        "drafted X4 capture(s); ingest needs one range axis per experiment, so draft it as its own experiment; run "
        f"`radarflow manifest init {tmp_path / 'xethru_recording_20240101_124000'}` for it"
    ) in text
    assert len(gaps) == 1 + 3  # the pose, and fps of the three datafloat files (the baseband-iq one has a sidecar)
