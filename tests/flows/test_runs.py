import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from radarflow.catalog import results as rs
from radarflow.catalog.storage import Location
from radarflow.catalog.store import Store
from radarflow.cli.main import app
from radarflow.flows.runs import parse_params, plan_units, resolve_params, run_unit
from radarflow.schemas.results import DETECTIONS, METRICS_TABLE

runner = CliRunner()


def test_parse_params_types():
    assert parse_params(["a=1", "b=0.5", "c=true", "d=[1, 2]", "e=exact"]) == {"a": 1, "b": 0.5, "c": True, "d": [1, 2], "e": "exact"}
    assert parse_params(["g=0,2.6", "h=-1.0, 1", "i=a,b", "j=1,x"]) == {"g": [0, 2.6], "h": [-1.0, 1], "i": "a,b", "j": "1,x"}
    with pytest.raises(ValueError, match="expected key=value"):
        parse_params(["oops"])


def test_unknown_param_lists_valid():
    with pytest.raises(ValueError, match="--param nope: .*valid parameters: "):
        resolve_params("mpl", {"nope": 1})


def test_a_check_across_parameters_reads_as_one_line_naming_them():
    with pytest.raises(ValueError, match=r"^--param: cfar_window=4, cfar_guard=7: both must be odd, with "
                                         r"1 <= cfar_guard < cfar_window \(the paper's 17 and 7\)$"):
        resolve_params("hydra", {"cfar_window": 4})


def test_run_unit_writes_spec_tables_and_is_idempotent(uwb_store):
    s = Store(uwb_store)
    units = plan_units(s, "mpl", "flow-uwb")
    assert [u.trial for u in units] == ["t000", "t001"]
    out1 = run_unit(uwb_store, "mpl", units[0], {}, "adhoc")
    out2 = run_unit(uwb_store, "mpl", units[0], {}, "adhoc")
    assert out1["run_keys"] == out2["run_keys"]  # deterministic
    root = Path(uwb_store) / "results"
    files = sorted(root.rglob("*.parquet"))
    assert len(files) == 4  # 2 variants x (detections, metrics); the re-run replaced, not added
    for f in files:
        assert f.parent.name == "algorithm=mpl" and f.parent.parent.name == "sweep_id=adhoc"
        assert f.name.startswith("part-") and f.name[5:21] in out1["run_keys"].values()
        schema = pq.read_schema(f)
        want = DETECTIONS if "detections" in f.parts else METRICS_TABLE
        assert schema.names == want.names
    cols, rows = rs.query(Location.parse(uwb_store), "SELECT run_key, metric, target_id, count(*) FROM metrics GROUP BY ALL HAVING count(*) > 1")
    assert rows == []
    cols, rows = rs.query(Location.parse(uwb_store), "SELECT DISTINCT variant, params_json FROM metrics ORDER BY variant")
    assert [r[0] for r in rows] == ["mpl", "sigma-superposition"]
    assert json.loads(rows[0][1])["sigma_i_m"] == 0.05  # defaults fully resolved into the row
    # MPL's localization_error per person: the distance to the nearest detection of the same run
    truth = {o["id"]: (o["x"], o["y"]) for o in json.loads(s.open("flow-uwb").attrs["truth"])
             if o["trial"] == "t000" for o in o["objects"] if o.get("role", "target") == "target"}
    n_dets = 0
    for key in out1["run_keys"].values():
        _, dets = rs.query(Location.parse(uwb_store), f"SELECT x_m, y_m FROM detections WHERE run_key = '{key}'")
        _, errs = rs.query(Location.parse(uwb_store), "SELECT target_id, value FROM metrics WHERE "
                                                      f"run_key = '{key}' AND metric = 'localization_error'")
        assert truth and sorted(t for t, _ in errs) == sorted(truth)
        n_dets += len(dets)
        for tid, value in errs:
            want = min((((x - truth[tid][0]) ** 2 + (y - truth[tid][1]) ** 2) ** 0.5 for x, y in dets), default=float("inf"))
            assert value == pytest.approx(want)
    assert n_dets > 0
    prod = s.open_product("flow-uwb", "mpl", out1["run_keys"]["mpl"])
    assert prod.attrs["run_key"] == out1["run_keys"]["mpl"] and "code_version" in prod.attrs
    # resume skips finished runs
    assert run_unit(uwb_store, "mpl", units[0], {}, "adhoc", resume=True)["skipped"] is True
    # a different parameter gives different keys
    other = run_unit(uwb_store, "mpl", units[0], {"sigma_i_m": 0.08}, "adhoc")
    assert set(other["run_keys"].values()).isdisjoint(out1["run_keys"].values())


def test_cli_run_query_summary_explain_through_prefect(uwb_store, tmp_path):
    r = runner.invoke(app, ["run", "mpl", "--experiment", "flow-uwb", "--store", uwb_store, "--sweep-id", "cli-test", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert len(out) == 2
    key = out[0]["run_keys"]["mpl"]
    r = runner.invoke(app, ["results", "query", "SELECT count(DISTINCT run_key) AS n FROM metrics WHERE sweep_id = 'cli-test'", "--store", uwb_store, "--json"])
    assert json.loads(r.stdout) == [{"n": 4}]
    r = runner.invoke(app, ["results", "summary", "--store", uwb_store, "--json"])
    assert any(row["metric"] == "chamfer" for row in json.loads(r.stdout))
    r = runner.invoke(app, ["results", "summary", "--store", uwb_store, "--json", "--sweep-id", "cli-test",
                            "--code-version", "current"])
    rows = json.loads(r.stdout)
    assert {row["metric"] for row in rows} >= {"chamfer", "detections"}
    r = runner.invoke(app, ["results", "summary", "--store", uwb_store, "--json", "--code-version", "0.0.0+older"])
    assert json.loads(r.stdout) == []
    r = runner.invoke(app, ["results", "explain", key, "--store", uwb_store, "--json"])
    info = json.loads(r.stdout)
    assert info["experiment"] == "flow-uwb" and info["params"]["sigma_i_m"] == 0.05 and info["sources"]
    # only the cells this run read (its trial's 3 positions), not the whole experiment's
    led = Store(uwb_store).ledger("flow-uwb")
    assert info["cells"] and all(c.endswith("__" + info["trial"]) for c in info["cells"]) and len(info["cells"]) < len(led)
    assert info["data_changed"] is False
    assert set(info["sources"]) == {src["path"] + "  sha256=" + src["sha256"][:16] for c in info["cells"]
                                    for src in led[c]["sources"]}
    r = runner.invoke(app, ["results", "query", "SELEC nonsense", "--store", uwb_store])
    assert r.exit_code == 2 and "SQL error" in r.stderr
    r = runner.invoke(app, ["run", "mpl", "--experiment", "flow-uwb", "--store", uwb_store, "--param", "bogus=1"])
    assert r.exit_code == 2 and "--param bogus" in r.stderr
    r = runner.invoke(app, ["run", "hydra", "--experiment", "flow-uwb", "--store", uwb_store])
    assert r.exit_code == 2 and "needs a fmcw experiment" in r.stderr
    r = runner.invoke(app, ["plot", "cdf", "--algorithm", "mpl", "--store", uwb_store, "--out", str(tmp_path / "p")])
    assert r.exit_code == 0 and Path(r.stdout.strip()).stat().st_size > 1000
    r = runner.invoke(app, ["plot", "mpl", "--experiment", "flow-uwb", "--trial", "t000", "--store", uwb_store, "--out", str(tmp_path / "p")])
    assert r.exit_code == 0, r.output
    assert all(Path(p).stat().st_size > 1000 for p in r.stdout.split())
    r = runner.invoke(app, ["plot", "mpl", "--experiment", "flow-uwb", "--run-key", key, "--store", uwb_store,
                            "--out", str(tmp_path / "one"), "--json"])
    assert r.exit_code == 0, r.output
    (only,) = json.loads(r.stdout)
    assert Path(only).stat().st_size > 1000
    r = runner.invoke(app, ["plot", "mpl", "--experiment", "flow-uwb", "--run-key", "0" * 16, "--store", uwb_store])
    assert r.exit_code == 2 and "has run key '0000000000000000'; its run keys: " in r.stderr


def test_scene_file_end_to_end_double_bounce_finds_the_human_outside_the_beam(tmp_path, store_root):
    """A user's scene file (the shipped example, reduced to its ``beside`` trial and the empty room) -> real
    cascade files -> ingest -> hydra -> Parquet: the human at 40 deg, outside the 0 deg beam, found within 0.3 m
    by double bounce (with the background subtracted in the multi-bounce stages, the default), not by single."""
    from radarflow.flows.simulate import simulate
    from radarflow.schemas.scene import parse_scene

    text = (Path(__file__).parents[2] / "docs" / "scenes" / "around-corner.yaml").read_text()
    spec = parse_scene(text)
    assert set(spec.trials) == {"beside", "corner", "behind"}
    keep = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith(("corner:", "behind:")))
    (tmp_path / "s.yaml").write_text(keep)
    manifest = simulate("hydra-scene", tmp_path / "raw", overrides={"scene": str(tmp_path / "s.yaml"), "chirps": "2"})
    s = Store(store_root)
    s.ingest(manifest)
    (unit,) = plan_units(s, "hydra", "around-corner")
    assert unit.trial == "beside" and unit.background
    run_unit(store_root, "hydra", unit, {}, "adhoc")
    _, rows = rs.query(Location.parse(store_root), "SELECT variant, value FROM metrics WHERE metric = "
                                                   "'localization_error' AND target_id = 'human' ORDER BY variant")
    err = dict(rows)
    assert err["double-bounce"] < 0.3 and err["triple-bounce"] < 0.3
    assert err["single-bounce"] > 1.0 and err["baseline"] > 1.0

    # the picture of it (`radarflow plot hydra`): one PNG with the three orders' maps
    r = runner.invoke(app, ["plot", "hydra", "--experiment", "around-corner", "--trial", "beside", "--store", store_root,
                            "--out", str(tmp_path / "png")])
    assert r.exit_code == 0, r.output
    (png,) = [Path(p) for p in r.stdout.split()]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = runner.invoke(app, ["plot", "hydra", "--experiment", "around-corner", "--trial", "corner", "--store", store_root])
    assert r.exit_code == 2 and "trials with products: beside" in r.stderr
    r = runner.invoke(app, ["plot", "cdf", "--algorithm", "hydra", "--store", store_root, "--out", str(tmp_path / "png")])
    assert r.exit_code == 0, r.output
    assert Path(r.stdout.strip()).name == "cdf_hydra_localization_error.png"


def test_written_exact_maps_equal_an_independent_spec_sum(tmp_path, store_root):
    """What a user comparing the exact twin with their own sums does: read the IQ from the zarr store and the
    S1 / S2 detections from Parquet, evaluate the SPEC section 1 sums of eqs. 4, 9 and 10 directly (written out
    here, no radarflow model code), and compare with the ``power_*`` maps the run wrote (``method=exact``,
    ``window=none``; the multi-bounce maps average |sigma| over the anchors, triple pairs S1 x (S2 + S1))."""
    import numpy as np
    import xarray as xr
    from helpers_native import dist, spec_if  # tests/catalog, on the path (conftest): SPEC's model written out

    from radarflow.flows.simulate import simulate

    s = Store(store_root)
    s.ingest(simulate("hydra-fig11", tmp_path / "raw", overrides={"chirps": "2"}))
    (unit,) = plan_units(s, "hydra", "hydra-fig11")
    out = run_unit(store_root, "hydra", unit, {"method": "exact", "window": "none"}, "adhoc")
    maps = s.open_product("hydra-fig11", "hydra", out["run_keys"]["triple-bounce"]).load()
    assert (maps.attrs["method"], maps.attrs["window"]) == ("exact", "none")  # the map says which sum it holds
    ds = xr.open_zarr(Path(store_root) / "experiments" / "hydra-fig11", consolidated=False)
    ds = ds.isel(radar=0, pose=0, orientation=0, trial=0).load()

    y = ds["iq"].transpose("tx_config", "frame", "chirp", "rx", "sample").values.mean(axis=(1, 2))[0]
    w = ds["tx_weights"].values[0]
    tx, rx = ds["tx_pos"].values, ds["rx_pos"].values
    f0, slope = float(ds["start_freq_hz"].values[0]), float(ds["slope_hz_per_s"])
    t = float(ds["adc_start_s"]) + np.arange(y.shape[-1]) / float(ds["sample_rate_hz"])

    def sigma(tx_legs, rx_legs):  # (T,), (R,) leg lengths -> (1/W) sum_r sum_n y conj(sum_t w_t model_n)
        return np.sum(y * spec_if(tx_legs, rx_legs, w, f0, slope, t).conj()) / y.shape[-1]

    def local(xy_global):  # the radar sits at the origin with yaw 90 deg: local x = global y, local y = -global x
        return np.array([xy_global[1], -xy_global[0]])

    _, rows = rs.query(Location.parse(store_root), "SELECT variant, x_m, y_m FROM detections")
    s1 = [local(r[1:]) for r in rows if r[0] == "single-bounce"]
    s2 = [local(r[1:]) for r in rows if r[0] == "double-bounce"]
    assert len(s1) >= 1 and len(s2) >= 1
    rng = np.random.default_rng(0)
    r_m, az = maps["range_m"].values, np.radians(maps["azimuth_deg"].values)
    models = {
        "single_bounce": lambda p: abs(sigma(dist(tx, p), dist(rx, p))) ** 2,
        "double_bounce": lambda p: np.mean([abs(sigma(dist(tx, a) + dist(a, p), dist(rx, p))) for a in s1]) ** 2,
        "triple_bounce": lambda p: np.mean([abs(sigma(dist(tx, a) + dist(a, p), dist(p, b) + dist(b, rx)))
                                            for a in s1 for b in s2 + s1]) ** 2,
    }
    for name, direct in models.items():
        power = maps[f"power_{name}"].values
        cells = np.argwhere(np.isfinite(power))
        assert len(cells) > 1000, name
        for i, j in cells[rng.choice(len(cells), 12, replace=False)]:
            p = np.array([r_m[i] * np.cos(az[j]), r_m[i] * np.sin(az[j])])
            assert abs(direct(p) - power[i, j]) <= 1e-5 * np.nanmax(power), (name, r_m[i], np.degrees(az[j]))


@pytest.mark.parametrize("leave_out", [None, "timestamps"])
def test_native_capture_built_from_spec_alone_runs_hydra(tmp_path, store_root, leave_out):
    """A cascade capture written by another tool as a SPEC section 3 native file (element table, IF model and
    beam weights written out from SPEC's text, no radarflow code) ingests and runs: the target at 40 deg,
    outside the 0 deg beam, is found by double bounce within 0.1 m and missed by single bounce. SPEC holds
    ``frame_time_s`` only "where the files hold timestamps", so a file without it (and without the ``source``
    provenance attr, which ingest writes itself) imports with NaN times."""
    import numpy as np
    from helpers_native import spec_fmcw_cascade, write_native_experiment  # tests/catalog, on the path (conftest)

    ds = spec_fmcw_cascade()
    if leave_out:
        ds = ds.drop_vars("frame_time_s")
        del ds.attrs["source"]
    s = Store(store_root)
    s.ingest(write_native_experiment(tmp_path / "raw", ds, "hand-fmcw"))
    assert np.isnan(s.open("hand-fmcw")["frame_time_s"].values).all() == bool(leave_out)
    (unit,) = plan_units(s, "hydra", "hand-fmcw")
    run_unit(store_root, "hydra", unit, {}, "adhoc")
    _, rows = rs.query(Location.parse(store_root), "SELECT variant, value FROM metrics WHERE metric = "
                                                   "'localization_error' AND target_id = 'h1'")
    err = dict(rows)
    assert err["double-bounce"] < 0.1 and err["triple-bounce"] < 0.1
    assert err["single-bounce"] > 1.0


def test_hydra_on_a_tdm_mimo_dca1000_capture_fast_equals_exact(tmp_path, store_root):
    """A single-chip TDM-MIMO radar (AWR1843BOOST, TX0 and TX2 in turn) through its real DCA1000 files: ingest and
    Hydra run (the two configurations combined coherently, ``tx_combine=auto``), the metal cylinder in view is S1
    within 0.15 m, and the fast kernels give the exact twin's detections and maps."""
    import numpy as np
    import yaml

    from radarflow.flows.simulate import write_capture
    from radarflow.ops.fmcw_sim import FmcwChirp, RadarPose, simulate_radar, tdm_weights
    from radarflow.ops.scenario_tools import chirp_kwargs
    from radarflow.ops.scenarios import SimulatedCapture
    from radarflow.ops.scene import PointObject, Scene, build_arrays

    chirp = FmcwChirp(77e9, 60e12, 10e6, 256, 6e-6, 7e-6, 40e-6)
    cyl, human = PointObject("c", "cylinder", -0.6, 1.8), PointObject("h", "human", 1.6, 1.2)
    cap = simulate_radar(build_arrays(Scene((cyl, human))), RadarPose("ti-awr1843boost", 0.0, 0.0, 90.0), chirp,
                         tdm_weights(3, [0, 2]), n_frames=1, n_chirps=2, rng=np.random.default_rng(0), max_order=2)
    write_capture(SimulatedCapture("ti-dca1000", "raw/cap", {"iq": cap.iq},
                                   {"chirp": chirp_kwargs(chirp), "model": "ti-awr1843boost", "tx_order": [0, 2]}), tmp_path)
    (tmp_path / "experiment.yaml").write_text(yaml.safe_dump({
        "experiment": "tdm-1843", "kind": "fmcw",
        "radars": [{"name": "awr", "model": "ti-awr1843boost", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}],
        "captures": [{"radar": "awr", "pose": 0, "trial": "t000", "format": "ti-dca1000", "path": "raw/cap_Raw_0.bin"}],
        "truth": [{"trial": "t000", "objects": [{"id": "c", "kind": "cylinder", "x": -0.6, "y": 1.8},
                                                {"id": "h", "kind": "human", "x": 1.6, "y": 1.2}]}],
    }))
    s = Store(store_root)
    s.ingest(tmp_path / "experiment.yaml")
    (unit,) = plan_units(s, "hydra", "tdm-1843")
    coarse = {"range_min_m": 1.0, "range_max_m": 3.5, "range_step_m": 0.1, "azimuth_step_deg": 2.0}
    runs = {m: run_unit(store_root, "hydra", unit, {**coarse, "method": m}, m) for m in ("fast", "exact")}
    _, rows = rs.query(Location.parse(store_root), "SELECT sweep_id, variant, x_m, y_m FROM detections "
                                                   "ORDER BY sweep_id, variant, x_m, y_m")
    by = {m: [r[1:] for r in rows if r[0] == m] for m in runs}
    assert by["fast"] and [(v, round(x, 6), round(y, 6)) for v, x, y in by["fast"]] == \
        [(v, round(x, 6), round(y, 6)) for v, x, y in by["exact"]]
    s1 = [np.array([x, y]) for v, x, y in by["fast"] if v == "single-bounce"]
    assert min(np.hypot(*(p - [-0.6, 1.8])) for p in s1) < 0.15
    maps = {m: s.open_product("tdm-1843", "hydra", r["run_keys"]["triple-bounce"]).load() for m, r in runs.items()}
    for order in ("single_bounce", "double_bounce", "triple_bounce"):
        f, e = maps["fast"][f"power_{order}"].values, maps["exact"][f"power_{order}"].values
        assert np.isfinite(e).sum() > 100, order
        assert np.nanmax(np.abs(f - e)) <= 2e-3 * np.nanmax(e), order  # power: twice the 1e-3 amplitude agreement


def test_hydra_on_a_cascade_tdm_mimo_capture_finds_c3_behind_the_radar(tmp_path, store_root):
    """Fig. 11 recorded with the cascade in TDM-MIMO mode (``--set tx=tdm``: TX4..TX12 in turn, written as real
    cascade files): the nine configurations are imaged coherently as the 86-element virtual array, and the
    cylinder C3 behind the radar, which no single-bounce path reaches, is found by triple bounce."""
    from radarflow.flows.simulate import simulate

    path = simulate("hydra-fig11", tmp_path / "raw", seed=0, overrides={"tx": "tdm", "frames": "1", "chirps": "2"})
    s = Store(store_root)
    s.ingest(path)
    assert s.open("hydra-fig11").sizes["tx_config"] == 9  # one configuration per TX, no beams
    (unit,) = plan_units(s, "hydra", "hydra-fig11")
    run_unit(store_root, "hydra", unit, {}, "tdm")
    _, rows = rs.query(Location.parse(store_root), "SELECT variant, value FROM metrics WHERE metric = 'localization_error' "
                                                   "AND target_id = 'c3' AND variant <> 'baseline'")
    err = dict(rows)
    assert err["single-bounce"] > 1.0 and err["double-bounce"] > 1.0  # behind the radar: no direct leg
    assert err["triple-bounce"] < 0.3


def test_stored_exact_maps_equal_an_independent_spec_sum_at_the_recorded_anchors(tmp_path, store_root):
    """A beam sweep, where each beam averages over its own anchors: the product's ``anchors`` attr records, per
    beam, the S1 points of eq. 9 and the pairs of eq. 10; with ``beam_maps=true`` each beam's power maps
    (``method=exact``, ``window=none``) equal SPEC section 1's direct sums at those anchors, evaluated here
    from scratch (own path lengths and IF model), and the ``power_*`` maps are their maximum (the
    single-beam case from the Parquet detections is the test above)."""
    import numpy as np
    from helpers_native import dist, spec_if  # tests/catalog, on the path (conftest): SPEC's model written out

    from radarflow.flows.simulate import simulate

    path = simulate("hydra-fig17", tmp_path / "raw", seed=1, overrides={"reflectors": "2", "positions": "1",
                                                                        "beam_step_deg": "40", "chirps": "2"})
    s = Store(store_root)
    s.ingest(path)
    (unit,) = plan_units(s, "hydra", "hydra-fig17")
    params = {"method": "exact", "window": "none", "range_step_m": 0.12, "azimuth_step_deg": 3.0, "beam_maps": True}
    res = run_unit(store_root, "hydra", unit, params, "check")
    prod = s.open_product("hydra-fig17", "hydra", res["run_keys"]["triple-bounce"]).load()
    cell = s.open("hydra-fig17", dask=False).sel(radar="cascade", pose=0, orientation=0.0, trial=unit.trial).load()

    iq = cell["iq"].where(cell["frame_valid"]).mean(("frame", "chirp")).transpose("tx_config", "rx", "sample").values
    w_all = cell["tx_weights"].transpose("tx_config", "tx").values
    tx, rx = cell["tx_pos"].transpose("tx", "xy").values, cell["rx_pos"].transpose("rx", "xy").values
    f0s, slope, fs = cell["start_freq_hz"].values, float(cell["slope_hz_per_s"]), float(cell["sample_rate_hz"])
    t_n = float(cell["adc_start_s"]) + np.arange(iq.shape[-1]) / fs

    def sigma(c, legs_tx, legs_rx):  # (1/W) sum_r sum_n y conj(sum_t w_t model_n(L_tr)), SPEC section 1
        return np.sum(iq[c] * spec_if(legs_tx, legs_rx, w_all[c], f0s[c], slope, t_n).conj()) / len(t_n)

    beams = [{k: np.asarray(v, float) if k != "tx_configs" else v for k, v in b.items()}
             for b in json.loads(prod.attrs["anchors"])]
    assert len(beams) == 3 and len({b["double_bounce"].tobytes() for b in beams}) > 1  # anchors differ by beam
    r, az = prod["range_m"].values, np.deg2rad(prod["azimuth_deg"].values)
    for order in ("single_bounce", "double_bounce", "triple_bounce"):
        cube, stored = prod[f"power_{order}_beam"].values, prod[f"power_{order}"].values
        assert np.array_equal(np.fmax.reduce(cube, axis=0), stored, equal_nan=True)  # the map: the beams' maximum
        for k, b in enumerate(beams):
            (c,) = b["tx_configs"]  # a beamformed capture: one configuration per beam
            ii, jj = np.nonzero(np.isfinite(cube[k]))
            assert (len(ii) > 0) == (order == "single_bounce" or len(b[order]) > 0), (order, k)
            for i, j in list(zip(ii, jj))[:: max(1, len(ii) // 8)][:8]:
                p = r[i] * np.array([np.cos(az[j]), np.sin(az[j])])
                if order == "single_bounce":
                    want = abs(sigma(c, dist(tx, p), dist(rx, p))) ** 2
                elif order == "double_bounce":
                    want = np.mean([abs(sigma(c, dist(tx, a) + dist(a, p), dist(rx, p))) for a in b[order]]) ** 2
                else:
                    want = np.mean([abs(sigma(c, dist(tx, a) + dist(a, p), dist(p, q) + dist(rx, q)))
                                    for a, q in b[order]]) ** 2
                assert cube[k, i, j] == pytest.approx(want, rel=1e-5), (order, k, i, j)
    # the double-bounce maps leave out the recorded azimuth interval (the swept sector, mainlobe_scope=sweep)
    azd, cube = prod["azimuth_deg"].values, prod["power_double_bounce_beam"].values
    checked = [k for k, b in enumerate(beams) if len(b["double_bounce"])]
    assert checked
    for k in checked:
        lo, hi = beams[k]["double_bounce_excluded_deg"]
        inside = (azd >= lo) & (azd <= hi)
        assert inside.any() and not np.isfinite(cube[k][:, inside]).any(), k
        edges = [j for j in (np.flatnonzero(azd < lo)[-1:], np.flatnonzero(azd > hi)[:1]) if j.size]
        assert edges and all(np.isfinite(cube[k][:, j]).any() for j in edges), k  # evaluated right up to it


def test_a_target_outside_the_image_grid_is_named_in_a_warning():
    import numpy as np
    import xarray as xr

    from radarflow.flows.runs import _extent_warnings

    maps = xr.Dataset(coords={"x": np.linspace(-0.8, 0.7, 5), "y": np.linspace(0.0, 1.7, 5)})
    truth = [{"id": "near", "kind": "human", "x": 0.0, "y": 1.0},
             {"id": "board", "kind": "plane", "points": [[-0.4, 1.5], [0.4, 2.1]]},
             {"id": "far", "kind": "human", "x": 0.0, "y": 2.5},
             {"id": "wall", "kind": "human", "x": 0.0, "y": 3.0, "role": "reflector"}]
    got = _extent_warnings("muldar", maps, truth)
    assert [w.split(" lies")[0] for w in got] == ["target 'board'", "target 'far'"]
    assert "partly outside the image (x -0.80..0.70 m, y 0.00..1.70 m)" in got[0]
    assert got[1].endswith("widen the grid with --param grid_x_m=XMIN,XMAX --param grid_y_m=YMIN,YMAX")
    assert _extent_warnings("hydra", maps, truth) == []


def test_hydra_on_a_four_rx_radar_puts_a_point_at_its_power_peak(tmp_path, store_root):
    """AWR1843, one TX: the 4-RX lobe (first nulls +-42 deg) is wider than the CFAR guard, so the TCR peaks on
    its flank (0.57 m off here); ``peak_location="auto"`` takes the region's power peak (found by an outside
    review, 2026-12-21).  Simulated with the exact per-element model, not the imaging code."""
    import numpy as np
    import yaml

    from radarflow.flows.simulate import write_capture
    from radarflow.ops.fmcw_sim import FmcwChirp, RadarPose, simulate_radar, tdm_weights
    from radarflow.ops.scenario_tools import chirp_kwargs
    from radarflow.ops.scenarios import SimulatedCapture
    from radarflow.ops.scene import PointObject, Scene, build_arrays

    chirp = FmcwChirp(77e9, 60e12, 10e6, 256, 6e-6, 7e-6, 40e-6)
    r, az = 3.0, -35.0  # radar-local; the radar faces +y
    gx, gy = -r * np.sin(np.radians(az)), r * np.cos(np.radians(az))
    cap = simulate_radar(build_arrays(Scene((PointObject("c", "cylinder", gx, gy),))), RadarPose("ti-awr1843boost", 0.0, 0.0, 90.0),
                         chirp, tdm_weights(3, [0]), n_frames=1, n_chirps=2, rng=np.random.default_rng(0), max_order=1)
    write_capture(SimulatedCapture("ti-dca1000", "raw/cap", {"iq": cap.iq},
                                   {"chirp": chirp_kwargs(chirp), "model": "ti-awr1843boost", "tx_order": [0]}), tmp_path)
    (tmp_path / "experiment.yaml").write_text(yaml.safe_dump({
        "experiment": "pt-1843", "kind": "fmcw",
        "radars": [{"name": "awr", "model": "ti-awr1843boost", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}],
        "captures": [{"radar": "awr", "pose": 0, "trial": "t000", "format": "ti-dca1000", "path": "raw/cap_Raw_0.bin"}],
        "truth": [{"trial": "t000", "objects": [{"id": "c", "kind": "cylinder", "x": float(gx), "y": float(gy)}]}],
    }))
    s = Store(store_root)
    s.ingest(tmp_path / "experiment.yaml")
    (unit,) = plan_units(s, "hydra", "pt-1843")
    for loc in ("auto", "tcr"):
        run_unit(store_root, "hydra", unit, {"azimuth_step_deg": 3.0, "max_order": 1, "peak_location": loc}, loc)
    _, rows = rs.query(Location.parse(store_root), "SELECT sweep_id, value FROM metrics WHERE metric = 'localization_error' "
                                                   "AND variant = 'single-bounce'")
    err = dict(rows)
    assert err["auto"] < 0.12 < 0.3 < err["tcr"], err
