from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import ChirpParams, FormatError
from radarflow.catalog.formats.muldar import decode_frames, encode_frames, write_muldar
from radarflow.schemas.conventions import C, fmcw_model
from radarflow.schemas.manifest import Capture, Pose, Radar

CHIRP = ChirpParams(
    start_freq_hz=77.01e9,
    slope_hz_per_s=38.816929e12,
    sample_rate_hz=2.15e6,
    adc_start_s=7e-6,
    idle_s=50e-6,
    ramp_end_s=128.5e-6,
    frame_period_s=0.01,
)
POSES = [(0.7285, 0.3531, 135.3847), (0.0, 0.0, 90.0), (-0.6939, 0.2795, 44.5802)]
NAMES = ["middle", "left", "right"]


def _iq(rng, n_frame=3, n_sample=256, scale=3000.0):
    shape = (6, n_frame, 1, 4, n_sample)
    return np.round(rng.normal(0, scale, shape)) + 1j * np.round(rng.normal(0, scale, shape))


def _radars(names=NAMES, model="ti-awr2243boost"):
    return [Radar(name=n, model=model, poses=[Pose(x=0.0, y=0.0, yaw_deg=90.0)]) for n in names]


def _reader(base: Path, rel: str, radars=None, **options):
    cap = Capture(pose=0, trial="t000", format="muldar", path=rel, options=options)
    return reader_for("muldar")(cap, base, _radars() if radars is None else radars)


@pytest.fixture
def recording(tmp_path):
    rng = np.random.default_rng(1)
    iq = {i: _iq(rng) for i in range(3)}
    folder = tmp_path / "adcData" / "metal" / "20251118_165138"
    write_muldar(folder, iq, chirp=CHIRP, poses=POSES, names=NAMES)
    return tmp_path, "adcData/metal/20251118_165138", iq


def test_round_trip_and_part_metadata(recording):
    base, rel, iq = recording
    reader = _reader(base, rel)
    parts = reader.probe()
    assert [p.radar for p in parts] == NAMES
    for k, part in enumerate(parts):
        assert (part.n_frame, part.n_tx_config, part.n_chirp, part.n_rx, part.n_sample) == (3, 6, 1, 4, 256)
        np.testing.assert_array_equal(part.tx_config_radar, [0, 0, 1, 1, 2, 2])
        expected_w = np.zeros((6, 2))
        expected_w[2 * k, 0] = expected_w[2 * k + 1, 1] = 1
        np.testing.assert_array_equal(part.tx_weights, expected_w)
        assert part.pose == dict(zip(("x", "y", "yaw_deg"), POSES[k]))
        np.testing.assert_array_equal(part.start_freq_hz, np.full(6, 77.01e9))
        assert part.slope_hz_per_s == CHIRP.slope_hz_per_s and part.sample_rate_hz == CHIRP.sample_rate_hz
        assert part.adc_start_s == 7e-6 and part.ramp_end_s == 128.5e-6
        assert part.idle_s == pytest.approx(50e-6, rel=1e-12)
        assert part.frame_valid.all() and part.extra_attrs["muldar_idx"] == k
        block = reader.read(part, 0, 3)
        assert block.dtype == np.complex64 and block.shape == (6, 3, 1, 4, 256)
        np.testing.assert_array_equal(block, iq[k].astype(np.complex64))
        np.testing.assert_array_equal(reader.read(part, 1, 3), block[:, 1:3])
        assert reader.read(part, 2, 2).shape == (6, 0, 1, 4, 256)
    assert [p.name for p in reader.sources()] == ["configs.yml", "radar_0.bin", "radar_1.bin", "radar_2.bin"]


def test_byte_layout_matches_public_reader(tmp_path):
    """I of (frame f, slot c, sample n, rx r) at 8((6f + c)256 + n) + r, Q at +4 (utils.readDCA1000)."""
    rng = np.random.default_rng(2)
    folder = tmp_path / "rec"
    write_muldar(folder, {0: _iq(rng, n_frame=2)}, chirp=CHIRP, poses=POSES[:1])
    raw = rng.integers(-2000, 2000, size=2 * 6 * 256 * 8, dtype=np.int16)
    raw.tofile(folder / "radar_0.bin")
    reader = _reader(tmp_path, "rec", radars=_radars(["a"]))
    block = reader.read(reader.probe()[0], 0, 2)
    for f, c, n, r in [(0, 0, 0, 0), (1, 5, 255, 3), (0, 3, 17, 2), (1, 2, 100, 1)]:
        i = 8 * ((f * 6 + c) * 256 + n) + r
        assert block[c, f, 0, r, n] == complex(raw[i], raw[i + 4])


def test_configs_yml_is_public_recorder_yaml_dump(recording):
    base, rel, _ = recording
    text = (base / rel / "configs.yml").read_text()
    params = yaml.safe_load(text)
    assert text == yaml.dump(params)  # yaml.dump(params) as MultiRadarManager writes it
    assert params["chirp_cfg"] == {"num_frame": 1, "num_chirp": 1, "num_config": 6, "num_adc": 256, "num_ch": 4}
    assert params["ramp_cfg"]["f0"] == 77.01e9 and params["ramp_cfg"]["idel_time"] == pytest.approx(50.0)
    assert [r["idx"] for r in params["activated_radar"]] == [0, 1, 2]
    assert params["activated_radar"][2]["mono_chirp_idx"] == [4, 5]
    assert params["activated_radar"][0]["pose"] == list(POSES[0])
    assert (base / rel / "radar_0.bin").stat().st_size == 3 * 24_576


def test_writer_rounds_and_clips_to_int16(tmp_path):
    iq = np.zeros((6, 1, 1, 4, 256), complex)
    iq[0, 0, 0, 0, :3] = [40000.0 - 50000j, 1.4 + 2.6j, -1.6 - 0.4j]
    write_muldar(tmp_path / "r", {0: iq}, chirp=CHIRP, poses=POSES[:1])
    reader = _reader(tmp_path, "r", radars=_radars(["a"]))
    got = reader.read(reader.probe()[0], 0, 1)[0, 0, 0, 0, :3]
    np.testing.assert_array_equal(got, np.array([32767 - 32768j, 1 + 3j, -2 - 0j], np.complex64))


def test_positive_delay_gives_positive_beat(tmp_path):
    """SPEC section 1: a path L gives a beat at +S L / c; the reader keeps I + jQ (no conjugation)."""
    length = 2.0
    t_n = CHIRP.adc_start_s + np.arange(256) / CHIRP.sample_rate_hz
    beat = 8000 * fmcw_model(np.array(length), t_n, 77.01e9, CHIRP.slope_hz_per_s)
    iq = np.broadcast_to(beat, (6, 1, 1, 4, 256))
    write_muldar(tmp_path / "r", {0: iq}, chirp=CHIRP, poses=POSES[:1])
    reader = _reader(tmp_path, "r", radars=_radars(["a"]))
    x = reader.read(reader.probe()[0], 0, 1)[0, 0, 0, 0]
    spec = np.abs(np.fft.fft(x, 4096))
    f_peak = np.fft.fftfreq(4096, 1 / CHIRP.sample_rate_hz)[np.argmax(spec)]
    expected = CHIRP.slope_hz_per_s * length / C
    assert f_peak > 0 and f_peak == pytest.approx(expected, abs=CHIRP.sample_rate_hz / 4096)


def test_start_frequency_quirk_warns_and_option_overrides(recording):
    base, rel, _ = recording
    part = _reader(base, rel).probe()[0]
    assert "outside the AWR2243 band" in part.extra_attrs["start_freq_warning"]
    assert "start_freq_hz" in part.extra_attrs["start_freq_warning"]
    parts = _reader(
        base, rel, start_freq_hz=76.01e9, rx_start_offsets_hz=[[0, 6e5, 4e5], [9e5, 0, 5e5], [1.2e6, 1e6, 0]]
    ).probe()
    np.testing.assert_array_equal(parts[1].start_freq_hz, np.full(6, 76.01e9))
    assert "start_freq_warning" not in parts[1].extra_attrs
    assert parts[1].extra_attrs["start_freq_source"] == "options.start_freq_hz"
    assert parts[2].extra_attrs["rx_start_offsets_hz"][2] == [1.2e6, 1e6, 0]
    assert parts[2].extra_attrs["rx_start_offset_hz_per_tx_config"] == [1.2e6, 1.2e6, 1e6, 1e6, 0, 0]


def test_two_radar_car_scene_leaves_absent_transmitter_slots_empty(tmp_path):
    rng = np.random.default_rng(3)
    write_muldar(tmp_path / "car", {0: _iq(rng, 1), 2: _iq(rng, 1)}, chirp=CHIRP, poses=POSES[:2])
    parts = _reader(tmp_path, "car", radars=_radars(["r0", "r2"])).probe()
    np.testing.assert_array_equal(parts[0].tx_config_radar, [0, 0, -1, -1, 1, 1])
    assert parts[1].tx_weights[4, 0] == 1 and parts[1].tx_weights[5, 1] == 1 and parts[1].tx_weights[:4].sum() == 0


def test_public_tree_parent_folder_and_python_tags(tmp_path):
    rng = np.random.default_rng(4)
    folder = tmp_path / "adcData" / "car" / "0_left_side_0" / "20251203_103626"
    write_muldar(folder, {0: _iq(rng, 1)}, chirp=CHIRP, poses=POSES[:1])
    cfg = folder / "configs.yml"
    cfg.write_text(
        cfg.read_text().replace("pose:\n  - 0.7285\n  - 0.3531\n  - 135.3847", "pose: !!python/tuple [0.5, 0.25, 80.0]")
    )
    parts = _reader(tmp_path, "adcData/car/0_left_side_0", radars=_radars(["a"])).probe()
    assert parts[0].pose == {"x": 0.5, "y": 0.25, "yaw_deg": 80.0}
    write_muldar(
        tmp_path / "adcData" / "car" / "0_left_side_0" / "20251203_110000",
        {0: _iq(rng, 1)},
        chirp=CHIRP,
        poses=POSES[:1],
    )
    with pytest.raises(FormatError, match="holds 2 MulDar recordings.*point the capture path at one"):
        _reader(tmp_path, "adcData/car/0_left_side_0", radars=_radars(["a"])).probe()


def test_partial_frame_is_one_line_error_or_truncated(recording):
    base, rel, iq = recording
    path = base / rel / "radar_2.bin"
    data = path.read_bytes()
    path.write_bytes(data[: 24_576 - 1])
    with pytest.raises(
        FormatError,
        match=r"radar_2\.bin is 24,575 bytes.*a frame is 24,576 bytes \(4 rx x 6 slots x 256 samples x 4 B\)",
    ) as e:
        _reader(base, rel).probe()
    assert "\n" not in str(e.value)
    path.write_bytes(data[: 2 * 24_576 + 100])
    reader = _reader(base, rel, truncate=True)
    part = reader.probe()[2]
    assert part.n_frame == 2 and part.stats == {"trailing_bytes": 100}
    np.testing.assert_array_equal(reader.read(part, 0, 2), iq[2][:, :2].astype(np.complex64))


def test_a_recording_shorter_than_num_trigger_warns_and_keeps_its_frames(recording):
    """configs.yml says 3 frames (num_trigger); radar_1.bin stopped after 2: a warning naming both, every frame kept."""
    base, rel, iq = recording
    path = base / rel / "radar_1.bin"
    path.write_bytes(path.read_bytes()[: 2 * 24_576])
    reader = _reader(base, rel)
    parts = reader.probe()
    assert [p.n_frame for p in parts] == [3, 2, 3]
    assert parts[1].extra_attrs["frame_count_warning"] == (
        "radar_1.bin holds 2 frames but configs.yml num_trigger is 3 (the recording stopped early); every frame in "
        "the file is used, as the public code does")
    assert "frame_count_warning" not in parts[0].extra_attrs and "frame_count_warning" not in parts[2].extra_attrs
    np.testing.assert_array_equal(reader.read(parts[1], 0, 2), iq[1][:, :2].astype(np.complex64))
    cfg = yaml.safe_load((base / rel / "configs.yml").read_text())
    cfg["num_trigger"] = 1
    (base / rel / "configs.yml").write_text(yaml.safe_dump(cfg))
    assert "more frames than triggered" in _reader(base, rel).probe()[0].extra_attrs["frame_count_warning"]


def test_ingest_prints_the_readers_warnings(recording, tmp_path):
    from typer.testing import CliRunner

    from radarflow.cli.main import app

    base, rel, _ = recording
    path = base / rel / "radar_1.bin"
    path.write_bytes(path.read_bytes()[: 2 * 24_576])
    manifest = base / "experiment.yaml"
    manifest.write_text(yaml.safe_dump({
        "experiment": "short-rec", "kind": "fmcw",
        "radars": [{"name": n, "model": "ti-awr2243boost", "poses": [dict(zip(("x", "y", "yaw_deg"), p))]} for n, p in zip(NAMES, POSES)],
        "captures": [{"pose": 0, "trial": "t000", "format": "muldar", "path": rel, "options": {"start_freq_hz": 76.01e9}}]}))
    r = CliRunner().invoke(app, ["ingest", str(manifest), "--store", str(tmp_path / "store")])
    assert r.exit_code == 0, r.output
    assert r.stderr.splitlines() == ["warning: radar_1.bin holds 2 frames but configs.yml num_trigger is 3 (the recording "
                                     "stopped early); every frame in the file is used, as the public code does"]
    assert "short-rec: ingested 3 cell(s)" in r.stdout


def test_inconsistencies_are_format_errors(recording):
    base, rel, _ = recording
    with pytest.raises(FormatError, match=r"activates 3 radar\(s\).*manifest lists 2"):
        _reader(base, rel, radars=_radars(["a", "b"])).probe()
    with pytest.raises(
        FormatError, match=r"order \['middle', 'left', 'right'\] but the manifest lists \['left', 'middle', 'right'\]"
    ):
        _reader(base, rel, radars=_radars(["left", "middle", "right"])).probe()
    with pytest.raises(FormatError, match="model 'ti-awr1843boost'.*'ti-awr2243boost'"):
        _reader(base, rel, radars=_radars(model="ti-awr1843boost")).probe()
    with pytest.raises(FormatError, match=r"unknown option\(s\) \['start_freq'\]; valid: start_freq_hz"):
        _reader(base, rel, start_freq=76e9).probe()
    with pytest.raises(FormatError, match="rx_start_offsets_hz.*3 x 3"):
        _reader(base, rel, rx_start_offsets_hz=[[0, 1], [1, 0]]).probe()
    (base / "adcData" / "empty").mkdir()
    with pytest.raises(FormatError, match="holds no configs.yml"):
        _reader(base, "adcData/empty").probe()
    cfg = base / rel / "configs.yml"
    text = cfg.read_text()
    cfg.write_text(text.replace("num_config: 6", "num_config: 4"))
    with pytest.raises(FormatError, match="num_config = 4 but radar idx 2 transmits in slots 4, 5"):
        _reader(base, rel).probe()
    cfg.write_text(text.replace("slope: ", "slope: fast #"))
    with pytest.raises(FormatError, match=r"ramp_cfg\.slope = 'fast' is not a number"):
        _reader(base, rel).probe()
    # a configs.yml in mmWave Studio units (MHz/us, ksps, us) instead of SI
    import yaml

    for key, val in (("slope", 38.816929), ("Fs", 2150), ("adc_start_time", 7), ("f0", 77.01)):
        data = yaml.safe_load(text)
        data["ramp_cfg"][key] = val
        cfg.write_text(yaml.safe_dump(data))
        with pytest.raises(FormatError, match=rf"ramp_cfg\.{key} = {val!r} is not a plausible value in .*ramp_cfg is in SI units"):
            _reader(base, rel).probe()
    cfg.write_text(text)
    _reader(base, rel).probe()  # the SI file itself passes
    (base / rel / "radar_1.bin").unlink()
    with pytest.raises(FormatError, match=r"radar_1\.bin is missing.*idx 1 \('left'\)"):
        _reader(base, rel).probe()


def test_writer_refuses_inconsistent_input(tmp_path):
    rng = np.random.default_rng(5)
    with pytest.raises(ValueError, match="one ramp_cfg.f0"):
        chirp = ChirpParams((77e9, 77e9, 77.1e9, 77e9, 77e9, 77e9), 1e13, 2e6, 7e-6, 1e-5, 1e-4)
        write_muldar(tmp_path / "a", {0: _iq(rng, 1)}, chirp=chirp, poses=POSES[:1])
    with pytest.raises(ValueError, match="same .*shape"):
        write_muldar(tmp_path / "b", {0: _iq(rng, 1), 1: _iq(rng, 2)}, chirp=CHIRP, poses=POSES[:2])
    with pytest.raises(ValueError, match="need as many poses"):
        write_muldar(tmp_path / "c", {0: _iq(rng, 1)}, chirp=CHIRP, poses=POSES[:2])


@settings(max_examples=30, deadline=None)
@given(
    shape=st.tuples(st.integers(1, 8), st.integers(1, 3), st.integers(1, 4), st.integers(1, 16)),
    seed=st.integers(0, 2**16),
)
def test_encode_decode_is_int16_rounding_for_any_shape(shape, seed):
    """Property: decode(encode(x)) == clip(rint(x)) for any (slot, frame, rx, sample) shape."""
    n_config, n_frame, n_rx, n_sample = shape
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 2e4, (n_config, n_frame, 1, n_rx, n_sample)) + 1j * rng.normal(
        0, 2e4, (n_config, n_frame, 1, n_rx, n_sample)
    )
    raw = encode_frames(x)
    assert raw.dtype == np.dtype("<i2") and raw.size == 2 * x.size
    expected = np.clip(np.rint(x.real), -32768, 32767) + 1j * np.clip(np.rint(x.imag), -32768, 32767)
    np.testing.assert_array_equal(decode_frames(raw, n_config, n_sample, n_rx), expected.astype(np.complex64))


def test_capture_naming_one_radar_gets_only_its_part(recording):
    base, rel, iq = recording
    cap = Capture(radar="left", pose=0, trial="t000", format="muldar", path=rel)
    reader = reader_for("muldar")(cap, base, _radars())
    [part] = reader.probe()
    assert part.radar == "left" and part.extra_attrs["frame_period_s"] == pytest.approx(0.01)
    np.testing.assert_array_equal(reader.read(part, 0, 3), iq[1].astype(np.complex64))


def _manifest(base: Path, rel: str, radars: list[dict], name: str = "poses") -> Path:
    path = base / "experiment.yaml"
    path.write_text(yaml.safe_dump({"experiment": name, "kind": "fmcw", "radars": radars,
                                    "captures": [{"pose": 0, "trial": "t000", "format": "muldar", "path": rel}]}))
    return path


def test_poses_left_out_of_the_manifest_come_from_configs_yml(recording, tmp_path):
    """SPEC 2: the format's own poses are used unless the manifest gives poses (which then win, with a note)."""
    from radarflow.catalog.store import Store

    base, rel, _ = recording
    s = Store(str(tmp_path / "store"))
    s.ingest(_manifest(base, rel, [{"name": n, "model": "ti-awr2243boost"} for n in NAMES]))
    ds = s.open("poses")
    np.testing.assert_allclose(ds.pose_xy.values[:, 0], [p[:2] for p in POSES], atol=1e-9)
    np.testing.assert_allclose(ds.pose_yaw_deg.values[:, 0], [p[2] for p in POSES], atol=1e-9)
    given = [{"name": n, "model": "ti-awr2243boost", "poses": [{"x": 1.0, "y": 2.0, "yaw_deg": 90.0}]} for n in NAMES]
    rep = s.ingest(_manifest(base, rel, given, "given"))
    notes = [w for w in rep.warnings if "configs.yml puts radar" in w]
    assert len(notes) == 3 and "configs.yml puts radar 'middle' at [0.7285, 0.3531, 135.385] but the " \
        "manifest's pose 0 is [1, 2, 90]; the manifest's pose is used" in notes[0]
    assert not [w for w in s.ingest(_manifest(base, rel, [{"name": n, "model": "ti-awr2243boost", "poses": [
        dict(zip(("x", "y", "yaw_deg"), p))]} for n, p in zip(NAMES, POSES)], "same")).warnings if "puts radar" in w]
    np.testing.assert_allclose(s.open("given").pose_xy.values[:, 0], [[1.0, 2.0]] * 3)


def test_poses_are_required_for_other_formats(tmp_path):
    from radarflow.schemas.manifest import ManifestError, parse_manifest

    m = {"experiment": "x", "kind": "fmcw", "radars": [{"name": "a", "model": "ti-awr1843boost"}],
         "captures": [{"radar": "a", "pose": 0, "trial": "t0", "format": "ti-dca1000", "path": "a.bin"}]}
    with pytest.raises(ManifestError, match=r"radars\[0\]\.poses: required for radar 'a' \(captured as ti-dca1000\); "
                                            r"only a MulDar recording's configs.yml can supply the poses"):
        parse_manifest(m)
