"""Outside review of ``format: native`` (a second lab writing experiments by hand from SPEC).

F1/F2: values with the right unit strings but wrong numbers are refused at plan time, for every
format, before anything is written; F3: a zip of the folder imports; F5: model and truth errors name
the file and variable; F10: an import keeps the file's description and ``capture_attrs``.
"""

from __future__ import annotations

import json
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from radarflow.catalog.formats.base import ChirpParams
from radarflow.catalog.formats.dca1000 import write_dca1000
from radarflow.catalog.formats.muldar import write_muldar
from radarflow.catalog.store import Store
from radarflow.schemas.datasets import build_fmcw
from radarflow.schemas.manifest import ManifestError, parse_manifest

sys.path.insert(0, str(Path(__file__).parent))
from helpers_native import spec_fmcw_cascade, spec_uwb, write_native_experiment  # noqa: E402


def _set(ds, name, values):
    """``ds`` with variable ``name``'s values replaced (its attrs, units included, kept)."""
    ds = ds.copy()
    ds[name] = ds[name].copy(data=np.asarray(values, ds[name].dtype))
    return ds


def _scaled(ds, name, factor):
    return _set(ds, name, ds[name].values * factor)


def _refused(tmp_path, ds, match):
    """Ingesting ``ds`` as a native file fails with ``match`` and writes nothing at all."""
    root = tmp_path / "store"
    m = write_native_experiment(tmp_path / "exp", ds, "review-native")
    with pytest.raises(ManifestError, match=match) as e:
        Store(root).ingest(m)
    assert not (root / "experiments").exists() and not (root / "ledger").exists()
    assert len(str(e.value).splitlines()) == 1
    return str(e.value)


def _ingests(tmp_path, ds, name="review-native", **manifest):
    m = write_native_experiment(tmp_path / name, ds, name)
    if manifest:
        m.write_text(yaml.safe_dump({**yaml.safe_load(m.read_text()), **manifest}))
    s = Store(tmp_path / "store")
    report = s.ingest(m)
    return s, report


def _swap_xy(ds):
    for k in ("rx_pos", "tx_pos"):
        ds = _set(ds, k, ds[k].values[..., ::-1])
    return ds


def _all_zero_weights(ds):
    return _set(ds, "tx_weights", np.zeros_like(ds["tx_weights"].values))


# ----------------------------------------------------------------------------- F1/F2: chirp constants
FMCW_CASES = {
    "start frequency in GHz numbers": (lambda ds: _scaled(ds, "start_freq_hz", 1e-9),
                                       r"radar 'r0' start_freq_hz\[tx_config=0\] is 77, outside the plausible 75-82 GHz "
                                       r"\(the ti-awr2243boost band 76-81 GHz.*it looks like GHz: store Hz"),
    "slope in MHz/us numbers": (lambda ds: _scaled(ds, "slope_hz_per_s", 1e-12),
                                r"slope_hz_per_s is 60, outside the plausible 0\.01-300 MHz/us.*it looks like MHz/us: store Hz/s"),
    "negative slope": (lambda ds: _scaled(ds, "slope_hz_per_s", -1),
                       r"slope_hz_per_s is -6e\+13; radarflow needs an up-chirp"),
    "slope past TI's maximum": (lambda ds: _scaled(ds, "slope_hz_per_s", 100),
                                r"slope_hz_per_s is 6e\+15, outside the plausible 0\.01-300 MHz/us"),
    "sample rate in Msps numbers": (lambda ds: _scaled(ds, "sample_rate_hz", 1e-6),
                                    r"sample_rate_hz is 10, outside the plausible 0\.1-50 Msps; it looks like Msps: store Hz"),
    "times in microseconds": (lambda ds: _scaled(_scaled(_scaled(ds, "idle_s", 1e6), "adc_start_s", 1e6), "ramp_end_s", 1e6),
                              r"adc_start_s is 6, outside the plausible 0-1 ms; it looks like microseconds: store seconds"),
    "idle in microseconds": (lambda ds: _scaled(ds, "idle_s", 1e6),
                             r"idle_s is 10, outside the plausible 0-10 ms; it looks like microseconds"),
    "samples past the ramp end": (lambda ds: _set(ds, "ramp_end_s", [7e-6]),
                                  r"samples until adc_start_s \+ n_sample / sample_rate_hz = 6 \+ 16 / 10 Msps = 7\.6 us, "
                                  r"after ramp_end_s = 7 us"),
    "every TX weight zero": (_all_zero_weights, r"native file 'data.zarr': tx_weights are all zero: no tx_config transmits"),
    "the transmitting radar silent in one slot": (
        lambda ds: _set(ds, "tx_weights", ds["tx_weights"].values * np.array([1, 0])[None, :, None]),
        r"tx_weights of radar 'r0' in tx_config 1 are all zero, but tx_config_radar says it transmits there"),
    "positions in millimetres": (lambda ds: _scaled(_scaled(ds, "rx_pos", 1e3), "tx_pos", 1e3),
                                 r"element positions \(rx_pos, tx_pos\) are not the element table of model 'ti-awr2243boost'.*"
                                 r"they look like millimetres: store metres"),
    "x and y swapped": (_swap_xy, r"x and y look swapped: store \(x, y\) with x along boresight"),
    "RX spacing twice the table's": (lambda ds: _scaled(ds, "rx_pos", 2),
                                     r"are not the element table of model 'ti-awr2243boost' \(within 1 mm.*store SPEC section 1's positions"),
    "reference point moved to the array centre": (
        lambda ds: _set(ds, "rx_pos", ds["rx_pos"].values - [0.0, 2.85e-3]).pipe(
            lambda d: _set(d, "tx_pos", d["tx_pos"].values - [0.0, 2.85e-3])),
        r"are not the element table of model 'ti-awr2243boost'"),
}


@pytest.mark.parametrize("case", sorted(FMCW_CASES))
def test_implausible_fmcw_values_are_refused_before_anything_is_written(tmp_path, case):
    """Each of the reviewer's silent unit slips: one line naming file, radar, variable, value, range and fix."""
    mutate, match = FMCW_CASES[case]
    msg = _refused(tmp_path, mutate(build_fmcw()), match)
    assert msg.count("captures[0] (data.zarr): native file 'data.zarr':") >= 1


UWB_CASES = {
    "bin length in millimetres": (lambda ds: _scaled(ds, "bin_length_m", 1e3),
                                  r"radar 'uwb' bin_length_m is 51\.4, outside the plausible 1 mm-1 m; it looks like millimetres: store metres"),
    "carrier in GHz numbers": (lambda ds: _scaled(ds, "carrier_hz", 1e-9),
                               r"carrier_hz is 7\.29, outside the plausible 2\.1-11\.6 GHz .*it looks like GHz: store Hz"),
    "frame rate zero": (lambda ds: _scaled(ds, "fps_hz", 0), r"fps_hz is 0, outside the plausible 0\.01-10000 frames/s"),
}


@pytest.mark.parametrize("case", sorted(UWB_CASES))
def test_implausible_uwb_values_are_refused(tmp_path, case):
    mutate, match = UWB_CASES[case]
    _refused(tmp_path, mutate(spec_uwb()), match)


def test_raw_formats_get_the_same_checks(tmp_path):
    """A DCA1000 capture whose profile starts at 60 GHz (not a 76-81 GHz chip) is refused at plan time too."""
    chirp = ChirpParams(60e9, 30e12, 10e6, 6e-6, 100e-6, 60e-6, frame_period_s=0.04)
    write_dca1000(tmp_path / "raw" / "cap", np.ones((2, 2, 2, 4, 16)), chirp=chirp, tx_order=[0, 2])
    (tmp_path / "raw" / "experiment.yaml").write_text(yaml.safe_dump({
        "experiment": "raw-60ghz", "kind": "fmcw",
        "radars": [{"name": "r", "model": "ti-awr1843boost", "poses": [{"x": 0, "y": 0, "yaw_deg": 90}]}],
        "captures": [{"radar": "r", "pose": 0, "trial": "t000", "format": "ti-dca1000", "path": "cap_Raw_0.bin"}]}))
    root = tmp_path / "store"
    with pytest.raises(ManifestError, match=r"captures\[0\] \(cap_Raw_0\.bin\): radar 'r' start_freq_hz\[tx_config=0\] is "
                                             r"6e\+10, outside the plausible 75-82 GHz"):
        Store(root).ingest(tmp_path / "raw" / "experiment.yaml")
    assert not (root / "experiments").exists()


def test_plausible_variants_still_ingest(tmp_path):
    """Mirrored boards, a subset of RX rows, positions within a fraction of a mm and the cascade all pass."""
    ds = build_fmcw(model="ti-awr1843boost")
    mirrored = _set(_set(ds, "rx_pos", ds["rx_pos"].values * [1, -1]), "tx_pos", ds["tx_pos"].values * [1, -1])
    _ingests(tmp_path, mirrored, "mirrored")
    _ingests(tmp_path, ds.isel(rx=[0, 2]), "rx-subset")  # a 2-RX DCA1000 capture (rxChannelEn 0x5)
    rng = np.random.default_rng(4)
    _ingests(tmp_path, _set(ds, "rx_pos", ds["rx_pos"].values + rng.uniform(-3e-4, 3e-4, ds["rx_pos"].shape)), "calibrated")
    _ingests(tmp_path, spec_fmcw_cascade(), "cascade")


def test_muldar_start_above_the_band_stays_a_warning(tmp_path):
    """The public configs.yml's 77.01e9 start sweeps past 81 GHz: a warning as before, not a plausibility error."""
    chirp = ChirpParams(77.01e9, 38.816929e12, 2.15e6, 7e-6, 50e-6, 128.5e-6, frame_period_s=0.01)
    iq = {i: np.ones((6, 2, 1, 4, 256)) for i in range(3)}
    names = ["middle", "left", "right"]
    write_muldar(tmp_path / "rec", iq, chirp=chirp, poses=[(0.0, 0.0, 90.0)] * 3, names=names)
    (tmp_path / "experiment.yaml").write_text(yaml.safe_dump({
        "experiment": "muldar-7701", "kind": "fmcw",
        "radars": [{"name": n, "model": "ti-awr2243boost", "poses": [{"x": 0, "y": 0, "yaw_deg": 90}]} for n in names],
        "captures": [{"pose": 0, "trial": "t000", "format": "muldar", "path": "rec"}]}))
    report = Store(tmp_path / "store").ingest(tmp_path / "experiment.yaml")
    assert len(report.written) == 3
    assert any("outside the AWR2243 band" in w for w in report.warnings)


# ----------------------------------------------------------------------------- F5: models and truth
def test_model_errors_name_the_file_variable_and_expected_size(tmp_path):
    _refused(tmp_path, _set(build_fmcw(), "radar_model", ["ti-awr2243-cascade"]),
             r"^\S+experiment.yaml: captures\[0\] \(data.zarr\): native file 'data.zarr': dimension 'tx' of tx_pos, "
             r"tx_elevated and tx_weights has 2 entries, but radar 'r0' is model 'ti-awr2243-cascade' with 12 TX "
             r"\(TX1..TX12\); fix radar_model or give those variables 12 TX rows$")
    shutil.rmtree(tmp_path / "exp")
    _refused(tmp_path, _set(build_fmcw(model="ti-awr1843boost"), "radar_model", ["ti-awr2243boost"]),
             r"dimension 'tx' .* has 3 entries, but radar 'r0' is model 'ti-awr2243boost' with 2 TX \(TX0, TX2\)")
    shutil.rmtree(tmp_path / "exp")
    _refused(tmp_path, _set(build_fmcw(), "radar_model", ["awr1843"]),
             r"captures\[0\] \(data.zarr\): native file 'data.zarr': variable 'radar_model' of radar 'r0' is 'awr1843'; "
             r"valid fmcw models: ti-awr2243-cascade, ti-awr2243boost, ti-awr1843boost")


def test_file_truth_naming_a_trial_the_file_lacks_is_refused(tmp_path):
    ds = spec_uwb()
    ds.attrs["truth"] = json.dumps([{"trial": "t009", "objects": [{"id": "h1", "kind": "human", "x": 0.5, "y": 2.0}]}])
    _refused(tmp_path, ds, r"native file 'data.zarr': attr 'truth' entry \[0\] names trial 't009', which the file does "
                           r"not hold \(its trials: 't000', 't001'\); fix the name or drop the entry")


def test_manifest_truth_for_a_native_capture_is_checked_against_the_file(tmp_path):
    truth = [{"trial": "t001", "objects": [{"id": "c1", "kind": "cylinder", "x": 0.1, "y": 1.5}]}]
    parse_manifest({"experiment": "x", "kind": "uwb", "captures": [{"format": "native", "path": "d.zarr"}], "truth": truth})
    s, _ = _ingests(tmp_path, spec_uwb(), "truth-ok", truth=truth)
    assert json.loads(s.open("truth-ok").attrs["truth"])[0]["objects"][0]["id"] == "c1"  # the manifest's truth wins
    m = write_native_experiment(tmp_path / "bad", spec_uwb(), "truth-bad")
    m.write_text(yaml.safe_dump({**yaml.safe_load(m.read_text()), "truth": [{**truth[0], "trial": "nope"}]}))
    with pytest.raises(ManifestError, match=r"truth\[0\]\.trial: 'nope' is not a trial of native file 'data.zarr' "
                                            r"\(its trials: 't000', 't001'\)"):
        s.ingest(m)


# ----------------------------------------------------------------------------- F3: zips of the folder
def _zip_folder(folder: Path, target: Path, prefix: str) -> Path:
    """Zip ``folder`` as ``zip -r`` would from above it: directory entries and paths under ``prefix``."""
    with zipfile.ZipFile(target, "w") as zf:
        parts = prefix.strip("/").split("/")
        for k in range(1, len(parts) + 1):
            zf.writestr("/".join(parts[:k]) + "/", b"")
        for p in sorted(folder.rglob("*")):
            name = f"{prefix}/{p.relative_to(folder).as_posix()}"
            zf.writestr(name + "/", b"") if p.is_dir() else zf.write(p, name)
    return target


@pytest.mark.parametrize("prefix", ["pt.zarr", "export/pt.zarr"])
def test_zip_of_the_folder_imports(tmp_path, prefix):
    """``zip -r pt.zip pt.zarr`` (one top folder, or one more level) opens the group inside the folder."""
    ds = spec_uwb()
    write_native_experiment(tmp_path / "src", ds, "zipped", fmt_path="pt.zarr")
    d = tmp_path / "zipped"
    d.mkdir()
    _zip_folder(tmp_path / "src" / "pt.zarr", d / "pt.zip", prefix)
    (d / "experiment.yaml").write_text(yaml.safe_dump(
        {"experiment": "zipped", "kind": "uwb", "captures": [{"format": "native", "path": "pt.zip"}]}))
    s = Store(tmp_path / "store")
    assert len(s.ingest(d / "experiment.yaml").written) == 4
    np.testing.assert_array_equal(s.open("zipped").iq.values, ds.iq.values)


def test_zip_without_a_group_says_how_to_zip(tmp_path):
    write_native_experiment(tmp_path / "src", spec_uwb(), "zipped", fmt_path="pt.zarr")
    d = tmp_path / "zipped"
    d.mkdir()
    with zipfile.ZipFile(d / "pt.zip", "w") as zf:  # two folders side by side: which one is the experiment?
        for top in ("a", "b"):
            for p in sorted((tmp_path / "src" / "pt.zarr").rglob("*")):
                if p.is_file():
                    zf.write(p, f"{top}/{p.relative_to(tmp_path / 'src' / 'pt.zarr').as_posix()}")
    (d / "experiment.yaml").write_text(yaml.safe_dump(
        {"experiment": "zipped", "kind": "uwb", "captures": [{"format": "native", "path": "pt.zip"}]}))
    with pytest.raises(ManifestError, match=r"native file 'pt.zip': no zarr group \(zarr.json\) at its root; zip the "
                                            r"folder's contents, not the folder \(cd pt.zarr && zip -r \.\./pt.zip \.\)"):
        Store(tmp_path / "store").ingest(d / "experiment.yaml")


# ----------------------------------------------------------------------------- F10: description, capture_attrs
def test_import_keeps_the_description_and_capture_attrs(tmp_path):
    """A MulDar ingest (reader notes, offsets) exported and imported without a description keeps all three."""
    chirp = ChirpParams(76.01e9, 38.816929e12, 2.15e6, 7e-6, 50e-6, 128.5e-6, frame_period_s=0.01)
    names = ["middle", "left", "right"]
    write_muldar(tmp_path / "raw" / "rec", {i: np.ones((6, 2, 1, 4, 256)) for i in range(3)}, chirp=chirp,
                 poses=[(0.0, 0.0, 90.0)] * 3, names=names)
    offsets = [[0.0, 1e5, 2e5], [-1e5, 0.0, 1e5], [-2e5, -1e5, 0.0]]
    (tmp_path / "raw" / "experiment.yaml").write_text(yaml.safe_dump({
        "experiment": "muldar-desc", "kind": "fmcw", "description": "three radars, metal plate",
        "radars": [{"name": n, "model": "ti-awr2243boost", "poses": [{"x": 0, "y": 0, "yaw_deg": 90}]} for n in names],
        "captures": [{"pose": 0, "trial": "t000", "format": "muldar", "path": "rec",
                      "options": {"rx_start_offsets_hz": offsets}}]}))
    s = Store(tmp_path / "store")
    s.ingest(tmp_path / "raw" / "experiment.yaml")
    (tmp_path / "imp").mkdir()
    s.export("muldar-desc", tmp_path / "imp" / "x.zip")
    for name, extra, want in (("muldar-back", {}, "three radars, metal plate"), ("muldar-new", {"description": "mine"}, "mine")):
        (tmp_path / "imp" / "experiment.yaml").write_text(yaml.safe_dump(
            {"experiment": name, "kind": "fmcw", **extra, "captures": [{"format": "native", "path": "x.zip"}]}))
        s.ingest(tmp_path / "imp" / "experiment.yaml")
        a, b = s.open("muldar-desc"), s.open(name)
        assert b.attrs["description"] == want
        assert json.loads(b.attrs["capture_attrs"]) == json.loads(a.attrs["capture_attrs"]) != {}
        assert json.loads(b.attrs["rx_start_offsets_hz"]) == offsets
