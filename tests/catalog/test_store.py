import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import dask
import numpy as np
import pytest
import xarray as xr
import yaml

from radarflow.catalog.store import Store, StoreError, open_experiment
from radarflow.schemas.datasets import build_fmcw, validate
from radarflow.schemas.manifest import ManifestError

sys.path.insert(0, str(Path(__file__).parent))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()} if root.exists() else {}


def test_hand_built_native_ingests_and_reads_back(tmp_path, store_root):
    ds = spec_uwb()
    m = write_native_experiment(tmp_path / "exp", ds, "hand-uwb")
    s = Store(store_root)
    rep = s.ingest(m)
    assert len(rep.written) == 4
    got = open_experiment("hand-uwb", store=store_root)
    validate(got, check_values=True)
    np.testing.assert_array_equal(got.iq.values, ds.iq.values)  # NaN in the same places, bits equal
    np.testing.assert_array_equal(got.frame_counter.values, ds.frame_counter.values)
    info = s.show("hand-uwb")
    assert info["dims"]["slow_time"] == 40 and info["n_captured"] == 4
    assert info["truth"][0]["objects"][0]["id"] == "h1"


def test_export_ingest_export_round_trip(tmp_path, store_root):
    ds = build_fmcw(trials=("a", "b"), orientations=(0.0, 90.0), n_frame=6)
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e1", ds, "rt-one"))
    for suffix in (".zip", ".zarr"):
        out = tmp_path / f"export{suffix}"
        s.export("rt-one", out)
        name = f"rt-two{suffix[1:]}"
        s.ingest(write_native_experiment_from(tmp_path / f"e2{suffix[1:]}", out, name))
        a, b = s.open("rt-one"), s.open(name)
        assert [k for k in a.variables if not a[k].identical(b[k])] == []
        np.testing.assert_array_equal(a.iq.values.view(np.uint64), b.iq.values.view(np.uint64))
        again = tmp_path / f"again{suffix}"
        s.export(name, again)
        x1 = _strip(xr.open_zarr(again if suffix == ".zarr" else _zip(again), consolidated=False))
        x0 = _strip(xr.open_zarr(out if suffix == ".zarr" else _zip(out), consolidated=False))
        assert x1.identical(x0)


def test_exporting_the_same_data_twice_gives_the_same_bytes(tmp_path, store_root):
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e1", build_fmcw(n_frame=3), "twice"))
    a = s.export("twice", tmp_path / "a.zip")
    time.sleep(2.1)  # zip time stamps have a 2 s resolution: the second export's files are written later
    b = s.export("twice", tmp_path / "b.zip")
    assert a.read_bytes() == b.read_bytes()  # so a re-export re-imports as "nothing to do"


def _strip(ds):
    """Drop what legitimately differs between two exports: the name and the provenance stamps."""
    ds.attrs = {k: v for k, v in ds.attrs.items() if k not in ("source", "experiment")}
    return ds


def _zip(p):
    import zarr

    return zarr.storage.ZipStore(p, mode="r")


def write_native_experiment_from(folder, native_path, name):
    import shutil

    import yaml

    folder.mkdir(parents=True)
    target = folder / native_path.name
    shutil.copytree(native_path, target) if native_path.is_dir() else shutil.copy(native_path, target)
    (folder / "experiment.yaml").write_text(
        yaml.safe_dump({"experiment": name, "kind": "fmcw", "captures": [{"format": "native", "path": target.name}]})
    )
    return folder / "experiment.yaml"


def test_reingest_does_nothing_and_overwrite_replaces(tmp_path, store_root):
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "idem")
    s = Store(store_root)
    s.ingest(m)
    before = _tree_bytes(Path(store_root) / "experiments")
    rep = s.ingest(m)
    assert rep.written == [] and "nothing to do" in rep.message
    after = _tree_bytes(Path(store_root) / "experiments")
    changed = [k for k in before if before[k] != after[k]]
    assert changed == []  # a re-run that changed nothing rewrites nothing
    stamp = s.open("idem").attrs["source"]
    with pytest.MonkeyPatch.context() as mp:  # nor does one from another code version
        mp.setattr("radarflow.catalog.store.code_version", lambda: "0.0.0+gother")
        assert s.ingest(m).written == []
    assert _tree_bytes(Path(store_root) / "experiments") == before and s.open("idem").attrs["source"] == stamp
    spec = yaml.safe_load(m.read_text())  # a manifest that only adds a description: said, and stored
    spec["description"] = "second look"
    m.write_text(yaml.safe_dump(spec))
    rep = s.ingest(m)
    assert rep.written == [] and rep.message.endswith("updated the description")
    assert s.open("idem").attrs["description"] == "second look"
    # changed layout -> refuse without --overwrite
    m2 = write_native_experiment(tmp_path / "e2", spec_uwb(n_slow=50, seed=9), "idem")
    with pytest.raises(StoreError, match=r"different layout \(dims slow_time \d+ -> 50\).*--overwrite"):
        s.ingest(m2)
    rep = s.ingest(m2, overwrite=True)
    assert len(rep.written) == 4 and s.open("idem").sizes["slow_time"] == 50


def test_changed_source_is_detected(tmp_path, store_root):
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "chg")
    s = Store(store_root)
    s.ingest(m)
    ds2 = spec_uwb(seed=42)
    ds2.to_zarr(tmp_path / "e" / "data.zarr", mode="w", consolidated=False, zarr_format=3)
    with pytest.raises(StoreError, match="changed since it was ingested"):
        s.ingest(m)


def test_open_is_lazy(tmp_path, store_root):
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e", spec_uwb(), "lazy"))
    calls = []

    def counting_get(dsk, keys, **kw):
        calls.append(keys)
        return dask.get(dsk, keys, **kw)

    with dask.config.set(scheduler=counting_get):
        ds = s.open("lazy")
        assert ds.iq.chunks is not None
        sel = ds.sel(pose=1, orientation=0.0, trial="t001")
        assert calls == []
        sel.iq.mean().compute()
    assert calls


def test_no_chunk_shared_between_cells(tmp_path, store_root):
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e", build_fmcw(trials=("a", "b"), n_pose=2, n_frame=7), "chunks"))
    ds = s.open("chunks")
    for name in ("iq", "captured", "frame_valid"):
        chunks = ds[name].encoding["chunks"]
        assert chunks[:4] == (1, 1, 1, 1), (name, chunks)
    assert ds.captured.encoding["chunks"] == (1, 1, 1, 1)


def test_bad_native_writes_nothing(tmp_path, store_root):
    ds = spec_uwb()
    iq = ds.iq.values.copy()
    iq[0, 0, 0, 0, 3, 2] = np.inf
    bad = ds.assign(iq=(ds.iq.dims, iq, ds.iq.attrs))
    m = write_native_experiment(tmp_path / "e", bad, "bad-native")
    with pytest.raises(ManifestError, match="NaN/inf in valid frames"):
        Store(store_root).ingest(m)
    assert not Path(store_root).exists() or _tree_bytes(Path(store_root)) == {}


def test_memory_url_store(tmp_path):
    s = Store("memory://radarflow-test/store")
    s.ingest(write_native_experiment(tmp_path / "e", spec_uwb(), "mem-exp"))
    assert s.experiments() == ["mem-exp"]
    assert s.open("mem-exp").iq.shape == (1, 2, 1, 2, 40, 30)
    s.delete("mem-exp")
    assert s.experiments() == []


def test_concurrent_ingest_of_same_experiment_is_refused(tmp_path, store_root):
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "locked")
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock = Path(store_root) / "locks" / "locked.lock"
        lock.parent.mkdir(parents=True)
        lock.write_text(str(holder.pid))
        with pytest.raises(StoreError, match=f"being written by another process \\(pid {holder.pid}\\)"):
            Store(store_root).ingest(m)
    finally:
        holder.kill()
        holder.wait()
    Store(store_root).ingest(m)  # stale lock of a dead process is broken
    assert Store(store_root).experiments() == ["locked"]


STEPS = ["template-written", "layout-written"] + [
    f"{step}:uwb__p{p}__o0__{t}" for p in (0, 1) for t in ("t000", "t001") for step in ("cell-block", "cell-data", "cell-ledger", "cell-captured")
]


def _ingest_subprocess(manifest, store, fault=None):
    env = dict(os.environ)
    if fault:
        env["RADARFLOW_FAULT"] = fault
    code = "import sys; from radarflow.catalog.store import Store; Store(sys.argv[2]).ingest(sys.argv[1])"
    return subprocess.run([sys.executable, "-c", code, str(manifest), str(store)], env=env, capture_output=True, timeout=120)


def _content(store: str, name: str):
    ds = Store(store).open(name)
    data = {k: ds[k].values for k in ds.variables}
    attrs = {k: v for k, v in ds.attrs.items() if k != "source"}
    src = json.loads(ds.attrs["source"])
    for k in ("ingested_utc", "manifest", "code_version"):  # provenance stamps
        src.pop(k, None)
    return data, attrs, src


def test_sigkill_at_every_step_then_rerun_equals_clean(tmp_path):
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "crashy")
    clean = str(tmp_path / "clean")
    assert _ingest_subprocess(m, clean).returncode == 0
    ref = _content(clean, "crashy")
    steps = STEPS[::2] + ["cell-captured:uwb__p1__o0__t001"]  # 10+ distinct points
    assert len(steps) >= 10
    for i, step in enumerate(steps):
        store = str(tmp_path / f"s{i}")
        r = _ingest_subprocess(m, store, fault=step)
        assert r.returncode == -signal.SIGKILL, (step, r.stderr[-500:])
        s = Store(store)
        if s.has("crashy"):
            ds = s.open("crashy")
            cap = ds.captured.values
            led = s.ledger("crashy")
            assert int(cap.sum()) <= len(led)  # nothing listed as captured without its ledger entry
            for key_idx in zip(*np.nonzero(cap)):
                r_, p, o, t = key_idx
                np.testing.assert_array_equal(ds.iq.values[key_idx], ref[0]["iq"][key_idx])
        assert _ingest_subprocess(m, store).returncode == 0
        got = _content(store, "crashy")
        for k in ref[0]:
            np.testing.assert_array_equal(got[0][k], ref[0][k], err_msg=f"{step}: {k}")
        assert got[1] == ref[1] and got[2] == ref[2], step


def test_product_write_is_staged_and_replaces_atomically(tmp_path, store_root):
    """Products are written under tmp/ and renamed into place: a rewrite replaces, nothing is left
    behind, and a writer killed mid-write (its staging folder left in tmp/) is invisible to readers."""
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e", spec_uwb(), "prod-exp"))
    maps = xr.Dataset({"m": (("y", "x"), np.arange(6.0).reshape(2, 3))})
    key = s.write_product("prod-exp", "mpl", "abc123", maps, {"run_key": "abc123", "params": {"w": 3}})
    assert key == "products/mpl/abc123"
    s.write_product("prod-exp", "mpl", "abc123", maps * 2, {"run_key": "abc123"})
    got = s.open_product("prod-exp", "mpl", "abc123")
    np.testing.assert_array_equal(got["m"].values, 2 * maps["m"].values)
    staging = Path(store_root) / "tmp" / "products"
    assert list(staging.iterdir()) == []
    # a killed writer's staging folder: not listed as a product, the store still opens
    (staging / "new-dead-1").mkdir()
    (staging / "new-dead-1" / "zarr.json").write_text("{")
    assert [k for k in s.loc.listdir("experiments", "prod-exp", "products", "mpl") if k != "zarr.json"] == ["abc123"]
    assert s.open("prod-exp").sizes == s.open("prod-exp").sizes


def test_open_reuses_metadata_only_while_the_experiment_is_unchanged(tmp_path, store_root):
    """Store.open keeps opened metadata per process; any ingest invalidates it, and callers get copies."""
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e", spec_uwb(), "cached"))
    for dask_backed in (True, False):
        a, b = s.open("cached", dask=dask_backed), s.open("cached", dask=dask_backed)
        a.attrs["scribble"] = 1
        assert "scribble" not in b.attrs and "scribble" not in s.open("cached", dask=dask_backed).attrs
        assert a.sizes["slow_time"] == 40
    new = spec_uwb(n_slow=50, seed=9)
    s.ingest(write_native_experiment(tmp_path / "e2", new, "cached"), overwrite=True)
    for dask_backed in (True, False):
        got = s.open("cached", dask=dask_backed)
        assert got.sizes["slow_time"] == 50
        np.testing.assert_array_equal(got.iq.values, new.iq.values)


def test_native_with_unstored_chunks_still_imports(tmp_path, store_root):
    """zarr leaves out chunks that hold only the fill value (a cell not captured, a run of dropped frames):
    such a file imports; only a claim no stored chunk can hold is refused (hardening case native_inflated_frame_claim)."""
    ds = spec_uwb(n_slow=64)
    iq, valid, cap = ds.iq.values.copy(), ds.frame_valid.values.copy(), ds.captured.values.copy()
    cap[0, 1, 0, 1] = False  # pose 1, trial t001 not captured: every chunk of it is the fill value
    iq[0, 1, 0, 1] = np.nan
    valid[0, 1, 0, 1] = False
    iq[0, 0, 0, 0, 32:] = np.nan  # pose 0, trial t000: its last 32 frames dropped
    valid[0, 0, 0, 0, 32:] = False
    ds = ds.assign(iq=(ds.iq.dims, iq, ds.iq.attrs), frame_valid=(ds.frame_valid.dims, valid, ds.frame_valid.attrs),
                   captured=(ds.captured.dims, cap, ds.captured.attrs))
    ds.iq.encoding["chunks"] = (1, 1, 1, 1, 8, 30)
    m = write_native_experiment(tmp_path / "e", ds, "sparse-native")
    chunks = tmp_path / "e" / "data.zarr" / "iq" / "c" / "0"
    gone = [chunks / "1" / "0" / "1" / str(k) / "0" for k in range(8)] + [chunks / "0" / "0" / "0" / str(k) / "0" for k in range(4, 8)]
    for p in gone:  # as a writer with write_empty_chunks=False leaves them out
        p.unlink()
    assert len([p for p in chunks.rglob("*") if p.is_file()]) == 4 * 8 - 12
    rep = Store(store_root).ingest(m)
    assert len(rep.written) == 3
    got = open_experiment("sparse-native", store=store_root)
    np.testing.assert_array_equal(got.iq.values[0, 0, 0, 0, :32], iq[0, 0, 0, 0, :32])
    np.testing.assert_array_equal(got.iq.values[0, 1, 0, 0], iq[0, 1, 0, 0])


def test_open_product_names_the_run_keys_it_has(tmp_path, store_root):
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "e", spec_uwb(), "prod-keys"))
    with pytest.raises(StoreError, match="has no product mpl/0123456789abcdef; run the algorithm first"):
        s.open_product("prod-keys", "mpl", "0123456789abcdef")
    s.write_product("prod-keys", "mpl", "a1b2c3d4e5f60718", xr.Dataset({"m": ("x", np.ones(3))}), {})
    for bad in ("0123456789abcdef", "zarr.json"):  # zarr.json: the algorithm group's own metadata, not a product
        with pytest.raises(StoreError, match=f"has no product mpl/{bad}; its mpl run keys: a1b2c3d4e5f60718$"):
            s.open_product("prod-keys", "mpl", bad)


def test_changed_source_is_named_among_a_cells_many_files(tmp_path, store_root):
    """A cascade cell reads 9 files; the error named the first (a JSON) whatever changed (found 2026-12-21)."""
    from radarflow.flows.simulate import simulate

    small = {"frames": "1", "chirps": "2", "max_order": "1", "facet_m": "0.1"}
    manifest = simulate("hydra-fig11", tmp_path / "raw", seed=0, overrides=small)
    s = Store(store_root)
    s.ingest(manifest)
    data = next((tmp_path / "raw").rglob("slave2_0000_data.bin"))
    blob = bytearray(data.read_bytes())
    blob[100] ^= 0xFF
    data.write_bytes(bytes(blob))
    with pytest.raises(StoreError, match=r"the content of source '[^']*slave2_0000_data\.bin' \(sha256\) changed"):
        s.ingest(manifest)


def test_x4_datafloat_and_baseband_iq_captures_share_one_experiment(tmp_path, store_root):
    """A baseband-iq header holds float32 (bin length 0.0514 reads 0.05139999836683273): it must still
    match a datafloat capture's 0.0514 (an outside review found them refused as different)."""
    from radarflow.catalog.formats.xethru import write_xethru_baseband_iq, write_xethru_datafloat

    rng = np.random.default_rng(3)
    frames = rng.normal(size=(30, 20)) + 1j * rng.normal(size=(30, 20))
    counters = np.arange(30)
    write_xethru_datafloat(tmp_path / "xethru_datafloat_20260101_000000.dat", frames, frame_counter=counters)
    write_xethru_baseband_iq(tmp_path / "xethru_baseband_iq_20260101_000100.dat", frames, frame_counter=counters,
                             fps_hz=17.0, range_offset_m=0.18, bin_length_m=0.0514, carrier_hz=7.29e9)
    (tmp_path / "experiment.yaml").write_text(yaml.safe_dump({
        "experiment": "x4-mixed", "kind": "uwb",
        "radars": [{"name": "x4", "model": "xethru-x4m03", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0},
                                                                    {"x": 0.5, "y": 0.0, "yaw_deg": 90.0}]}],
        "captures": [
            {"radar": "x4", "pose": 0, "trial": "t0", "format": "xethru-datafloat",
             "path": "xethru_datafloat_20260101_000000.dat", "options": {"fps": 17.0}},
            {"radar": "x4", "pose": 1, "trial": "t0", "format": "xethru-baseband-iq",
             "path": "xethru_baseband_iq_20260101_000100.dat"}]}))
    rep = Store(store_root).ingest(tmp_path / "experiment.yaml")
    assert len(rep.written) == 2
    ds = Store(store_root).open("x4-mixed")
    assert float(ds.bin_length_m.values[0]) == 0.0514  # the first capture's value
