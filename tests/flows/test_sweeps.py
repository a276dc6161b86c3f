import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import yaml

from radarflow.catalog import results as rs
from radarflow.catalog.storage import Location
from radarflow.catalog.store import Store
from radarflow.flows.sweeps import Grid, load_spec, plan, run_sweep

RADARFLOW = str(Path(sys.executable).parent / "radarflow")


def _spec(tmp_path, name="s1", **extra):
    spec = {
        "sweep_id": name,
        "algorithm": "mpl",
        "experiments": [{"name": "flow-uwb"}],
        "grid": {"product": {"sigma_i_m": [0.04, 0.06]}, "zip": {"window_bins": [5, 9], "min_subset": [2, 3]}},
        **extra,
    }
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


def test_grid_product_and_zip():
    g = Grid(product={"a": [1, 2], "b": [3]}, zip={"c": [5, 6], "d": [7, 8]})
    pts = g.points()
    assert len(pts) == 4 and {"a": 1, "b": 3, "c": 6, "d": 8} in pts
    with pytest.raises(ValueError, match="equal lengths"):
        Grid(zip={"c": [1], "d": [1, 2]})


def test_spec_errors_name_fields(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "Bad", "algorithm": "x", "experiments": []}))
    with pytest.raises(ValueError) as e:
        load_spec(p)
    msg = str(e.value)
    assert "sweep_id" in msg and "algorithm" in msg and "experiments" in msg
    p.write_text(yaml.safe_dump({"sweep_id": "ok", "algorithm": "mpl", "experiments": [{"name": "x"}], "grid": {"product": {"nope": [1]}}}))
    with pytest.raises(ValueError, match=r"bad.yaml: params / grid: nope: .*valid parameters: ") as e:
        load_spec(p)
    assert "--param" not in str(e.value)


@pytest.mark.parametrize("ref, match", [
    ({"name": "no-such"}, r"experiments\[0\]: no experiment 'no-such' in store"),
    ({"scenario": "hydra-fig99"}, r"experiments\[0\]: unknown scenario 'hydra-fig99'; valid: "),
    ({"scenario": "hydra-fig12-setup1", "set": {"rows": "2"}}, r"experiments\[0\]: scenario 'hydra-fig12-setup1' has no option 'rows'"),
    ({"scenario": "hydra-scene", "set": {"scene": "missing.yaml"}}, r"experiments\[0\]: .*missing.yaml"),
])
def test_a_bad_experiment_reference_is_one_line_before_any_cluster_starts(tmp_path, ref, match):
    """`sweep run` checks catalog names, scenarios and their options before the flow starts, so the user
    gets the one line, not a traceback from inside the Prefect flow."""
    from typer.testing import CliRunner

    from radarflow.cli.main import app

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "pre", "algorithm": "hydra", "experiments": [ref]}))
    r = CliRunner().invoke(app, ["sweep", "run", str(p), "--store", str(tmp_path / "store")])
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert __import__("re").search(match, lines[0]), lines[0]
    assert not (tmp_path / "store" / "experiments").exists()


def test_set_takes_yaml_numbers_and_lists_as_simulate_text(tmp_path):
    p = tmp_path / "n.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "n", "algorithm": "muldar", "experiments": [
        {"scenario": "muldar-planar", "set": {"snr_db": 25, "angles": [0, 30], "facet_m": 0.04, "frames": "2"}}]}))
    ref = load_spec(p).experiments[0]
    assert ref.set == {"snr_db": "25", "angles": "0,30", "facet_m": "0.04", "frames": "2"}


def test_a_sweep_names_where_each_simulated_experiment_came_from(tmp_path):
    from radarflow.flows.sweeps import experiment_sources, scenario_experiment_name

    p = tmp_path / "src.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "src", "algorithm": "hydra", "experiments": [
        {"scenario": "hydra-fig9", "seeds": [0, 1], "set": {"snr_db": 25}}]}))
    spec = load_spec(p)
    src = experiment_sources(spec)
    name = scenario_experiment_name(spec.experiments[0], 1)
    assert len(src) == 2 and src[name] == {"entry": 0, "scenario": "hydra-fig9", "seed": 1, "set": {"snr_db": "25"}}


def test_the_shipped_example_sweep_is_valid():
    from radarflow.flows.sweeps import preflight

    path = Path(__file__).parents[2] / "docs" / "sweeps" / "hydra-cap.yaml"
    spec = load_spec(path)
    preflight(Store("memory://unused"), spec, path)
    assert len(spec.param_sets()) == 4 and spec.experiments[0].scenario == "hydra-fig9"


def test_experiment_params_override_for_that_entry_only(uwb_store, tmp_path):
    p = tmp_path / "per.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "per", "algorithm": "mpl", "params": {"sigma_i_m": 0.05},
                                 "experiments": [{"name": "flow-uwb", "params": {"sigma_i_m": 0.07, "wall_distance_m": 1.2}},
                                                 {"name": "flow-uwb", "trials": ["t000"]}]}))
    jobs = plan(Store(uwb_store), load_spec(p))
    per = {(j["params"]["sigma_i_m"], j["params"].get("wall_distance_m")) for j in jobs}
    assert per == {(0.07, 1.2), (0.05, None)}
    p.write_text(yaml.safe_dump({"sweep_id": "per", "algorithm": "mpl",
                                 "experiments": [{"name": "flow-uwb", "params": {"nope": 1}}]}))
    with pytest.raises(ValueError, match=r"per.yaml: experiments\[0\].params / params / grid: nope: "):
        load_spec(p)


def _rows(store):
    cols, rows = rs.query(Location.parse(store), "SELECT run_key, metric, target_id, value FROM metrics WHERE metric != 'seconds' ORDER BY ALL")
    return [tuple(None if isinstance(v, float) and v != v else v for v in r) for r in rows]  # NaN -> None: comparable


def test_sweep_runs_on_dask_and_resumes(uwb_store, tmp_path, monkeypatch):
    import radarflow.flows.sweeps as sweeps

    p = _spec(tmp_path)
    out = run_sweep(p, uwb_store, progress=False)
    # 2 trials x (2 x 2) parameter sets
    assert out == {"sweep_id": "s1", "tasks": 8, "computed": 8, "skipped": 0, "stale_runs": 0}
    rows = _rows(uwb_store)
    keys = [(r[0], r[1], r[2]) for r in rows]
    assert len(keys) == len(set(keys)) and len({r[0] for r in rows}) == 16  # 8 tasks x 2 variants
    with monkeypatch.context() as m:  # nothing left to do: no cluster, no flow run
        m.setattr(sweeps, "local_cluster", lambda *a, **k: pytest.fail("a finished sweep started a cluster"))
        again = run_sweep(p, uwb_store, progress=False)
    assert again["skipped"] == 8 and _rows(uwb_store) == rows
    rec = json.loads((Path(uwb_store) / "results" / "sweeps" / "s1.json").read_text())
    assert rec["status"] == "complete" and rec["spec"]["sweep_id"] == "s1" and "flow-uwb" in rec["data_versions"]
    assert rec["experiments"] == {"flow-uwb": {"entry": 0, "catalog": "flow-uwb"}}
    assert rec["run_keys"] == sorted({r[0] for r in rows}) and again["stale_runs"] == 0
    # an edited spec: the runs it no longer makes are kept, counted, and left out of the record's run keys
    one = {"product": {"sigma_i_m": [0.04]}, "zip": {"window_bins": [5], "min_subset": [2]}}
    smaller = run_sweep(_spec(tmp_path, grid=one), uwb_store, progress=False)
    assert smaller["tasks"] == 2 and smaller["stale_runs"] == 12
    rec = json.loads((Path(uwb_store) / "results" / "sweeps" / "s1.json").read_text())
    assert len(rec["run_keys"]) == 4 and set(rec["run_keys"]) < {r[0] for r in rows}
    # summary and plot cdf of the sweep count its current runs only, unless --all-runs
    from typer.testing import CliRunner

    from radarflow.cli.main import app

    def n_rows(*extra, sweep=("--sweep-id", "s1")):
        r = CliRunner().invoke(app, ["results", "summary", *sweep, "--store", uwb_store, "--json", *extra])
        assert r.exit_code == 0, r.output
        return sum(row["n"] + row["undefined"] for row in json.loads(r.stdout) if row["metric"] == "chamfer"), r.stderr

    now, note = n_rows()
    everything, _ = n_rows("--all-runs")
    assert (now, everything) == (4, 16)  # chamfer: one row per run
    assert "note: 12 earlier runs of sweep 's1' are left out because the spec, a scene file or the data changed" in note
    assert n_rows(sweep=()) == (now, note)  # without --sweep-id each sweep counts its current runs, as the notebook does
    loc = Location.parse(uwb_store)
    left = rs.current_runs_clause(rs.connect(loc), loc, "s1", False, " AND sweep_id = ?", ["s1"])[2]
    assert left == rs.LeftOut(spec=12)


def _metrics_row(loc, key, params, code, sweep="why"):
    row = {"experiment": "e", "trial": "t0", "algorithm": "mpl", "variant": "mpl", "metric": "chamfer", "value": 0.1,
           "unit": "m", "run_key": key, "sweep_id": sweep, "params_json": json.dumps(params), "code_version": code,
           "data_version": "d"}
    rs.write_part(loc, "metrics", [row], sweep_id=sweep, algorithm="mpl", run_key=key)


@pytest.mark.parametrize("old, why", [
    ([("a", "v1")], "are left out because the code version changed;"),
    ([("c", "v2")], "are left out because the spec, a scene file or the data changed;"),
    ([("c", "v1")], "are left out because the code version and the spec, a scene file or the data changed;"),
    ([("a", "v1"), ("c", "v2"), ("c", "v1"), ("b", "v1")],
     "are left out: 2 because the code version changed, 1 because the spec, a scene file or the data changed, "
     "1 because the code version and the spec, a scene file or the data changed;"),
])
def test_the_left_out_note_says_whether_the_spec_or_the_code_changed(tmp_path, old, why):
    """The note said "runs that its spec no longer makes" for runs of an unchanged spec made by an earlier
    code version (outside review): the rows' code versions and settings tell the two apart."""
    loc = Location.parse(str(tmp_path / "store"))
    current = ["1" * 16, "2" * 16]
    for key, x in zip(current, "ab"):
        _metrics_row(loc, key, {"x": x}, "v2")
    for i, (x, code) in enumerate(old):
        _metrics_row(loc, f"{i + 3}" * 16, {"x": x}, code)
    _metrics_row(loc, "9" * 16, {"x": "z"}, "v0", sweep="other")  # another sweep's run is not counted
    loc.write_json({"status": "complete", "run_keys": current}, "results", "sweeps", "why.json")
    clause, args, left = rs.current_runs_clause(rs.connect(loc), loc, "why", False, " AND sweep_id = ?", ["why"])
    assert left.count == len(old) and args == [current]
    assert rs.left_out_note("why", left) == f"note: {len(old)} earlier runs of sweep 'why' {why} --all-runs includes them"
    assert rs.current_runs_clause(rs.connect(loc), loc, "why", True, " AND sweep_id = ?", ["why"])[2] == rs.LeftOut()
    assert rs.left_out_note("why", rs.LeftOut()) is None


def test_sigkilled_sweep_rerun_matches_uninterrupted(uwb_store, tmp_path):
    p = _spec(tmp_path, name="killed")
    env = {**os.environ}
    proc = subprocess.Popen([RADARFLOW, "sweep", "run", str(p), "--store", uwb_store, "--json"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    metrics_dir = Path(uwb_store) / "results" / "metrics" / "sweep_id=killed"
    deadline = time.time() + 240
    while time.time() < deadline and len(list(metrics_dir.rglob("*.parquet"))) < 3:
        time.sleep(0.2)
    helpers = psutil.Process(proc.pid).children(recursive=True)  # dask workers, the ephemeral Prefect server
    assert any("uvicorn" in " ".join(c.cmdline()) for c in helpers)
    os.kill(proc.pid, signal.SIGKILL)  # the CLI process only, as `kill -9 PID` or the OOM killer does
    proc.wait()
    _, alive = psutil.wait_procs(helpers, timeout=30)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # clean up before asserting
    assert not alive, [" ".join(c.cmdline())[:80] for c in alive]  # flows/reaper.py stopped every one
    partial = len(list(metrics_dir.rglob("*.parquet")))
    assert 0 < partial < 16, partial
    out = run_sweep(p, uwb_store, progress=False)
    assert out["skipped"] >= 1
    rows = _rows(uwb_store)
    keys = [(r[0], r[1], r[2]) for r in rows]
    assert len(keys) == len(set(keys))
    # the same sweep, uninterrupted, in a fresh results root gives the same values
    clean = tmp_path / "clean"
    import shutil

    shutil.copytree(uwb_store, clean, ignore=shutil.ignore_patterns("results"))
    run_sweep(p, str(clean), progress=False)
    assert _rows(str(clean)) == rows


def test_ctrl_c_stops_a_sweep_at_once_with_one_line(uwb_store, tmp_path):
    p = _spec(tmp_path, name="stopped")
    proc = subprocess.Popen([RADARFLOW, "sweep", "run", str(p), "--store", uwb_store], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    metrics_dir = Path(uwb_store) / "results" / "metrics" / "sweep_id=stopped"
    deadline = time.time() + 240
    while time.time() < deadline and not list(metrics_dir.rglob("*.parquet")):
        time.sleep(0.2)
    helpers = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
    _, alive = psutil.wait_procs(helpers, timeout=30)
    assert proc.returncode == 130
    # one line: neither Prefect's retries of its stopped server nor the resource tracker's clean-up notice
    assert err.strip().splitlines() == ["radarflow: interrupted; finished units are kept, run the sweep again to finish it"], err
    assert not alive
    rec = json.loads((Path(uwb_store) / "results" / "sweeps" / "stopped.json").read_text())
    assert rec["status"] == "interrupted"


def test_sweep_workers_get_this_process_api_server_not_their_own():
    """In ephemeral mode the worker env names the server this process's Prefect client uses; with a configured
    server (PREFECT_API_URL) the workers are left to it."""
    from prefect.server.api.server import SubprocessASGIServer
    from prefect.settings import PREFECT_API_URL, temporary_settings

    from radarflow.flows.sweeps import _shared_api_env

    env = _shared_api_env()
    assert env == {"PREFECT_API_URL": SubprocessASGIServer().api_url}
    _wait_http(env["PREFECT_API_URL"] + "/health", 60)
    with temporary_settings({PREFECT_API_URL: "http://127.0.0.1:9/api"}):
        assert _shared_api_env() == {}


def test_scheduled_sweep_on_real_prefect_server(uwb_store, tmp_path):
    import socket

    with socket.socket() as sck:
        sck.bind(("127.0.0.1", 0))
        port = sck.getsockname()[1]
    api = f"http://127.0.0.1:{port}/api"
    home = tmp_path / "prefect-home"
    env = {**os.environ, "PREFECT_HOME": str(home), "PREFECT_API_URL": api, "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    env.pop("PREFECT_SERVER_EPHEMERAL_ENABLED", None)
    p = _spec(tmp_path, name="nightly", grid={"product": {"sigma_i_m": [0.05]}})
    server = subprocess.Popen([RADARFLOW, "server", "start", "--port", str(port)], env=env, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    serve = None
    try:
        _wait_http(api + "/health", 120)
        serve = subprocess.Popen([RADARFLOW, "sweep", "schedule", str(p), "--interval", "5", "--store", uwb_store, "--api-url", api],
                                 env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        completed = _wait_completed_run(api, env, 300)
        assert completed, "no scheduled flow run completed"
        assert (Path(uwb_store) / "results" / "sweeps" / "nightly.json").exists()
        os.killpg(serve.pid, signal.SIGTERM)
        _, err = serve.communicate(timeout=60)
        # the scheduled run's cluster logged some 50 INFO lines a run, often ending in a CommClosedError traceback
        assert "distributed." not in err.decode() and "Traceback" not in err.decode(), err.decode()[-3000:]
        assert err.decode().strip().endswith("radarflow: schedule stopped; deployment paused"), err.decode()[-500:]
    finally:
        for proc in (serve, server):
            if proc is not None and proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(30)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()


def _wait_http(url, timeout):
    import urllib.request

    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.5)
    raise AssertionError(f"{url} did not answer within {timeout} s")


def _wait_completed_run(api, env, timeout):
    import urllib.request

    deadline = time.time() + timeout
    body = json.dumps({"flow_runs": {"state": {"type": {"any_": ["COMPLETED"]}}}, "limit": 10}).encode()
    while time.time() < deadline:
        req = urllib.request.Request(api + "/flow_runs/filter", data=body, headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                runs = json.loads(r.read())
            names = {run.get("name") for run in runs}
            if any(run.get("deployment_id") for run in runs):
                return names
        except OSError:
            pass
        time.sleep(2)
    return None


def test_a_scenario_whose_ingest_was_killed_is_finished_by_the_next_sweep(tmp_path):
    """SIGKILL during the on-demand ingest left the experiment listed with no captured cell, and every
    re-run of the sweep then failed; now the next ``plan`` finishes the ingest (and only that)."""
    from radarflow.flows.sweeps import ExperimentRef, SweepSpec, materialize

    store = str(tmp_path / "store")
    ref = {"scenario": "ttw-los", "set": {"positions": "3", "rotation": "false"}}
    code = ("import sys; from radarflow.catalog.store import Store; from radarflow.flows.sweeps import ExperimentRef, "
            f"materialize; materialize(Store({store!r}), ExperimentRef(**{ref!r}))")
    env = {**os.environ, "RADARFLOW_FAULT": "cell-captured:*"}  # killed right after the first cell's ledger entry
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == -signal.SIGKILL, r.stderr
    s = Store(store)
    (name,) = s.experiments()
    assert s.missing_cells(name)  # listed, but incomplete
    assert materialize(s, ExperimentRef(**ref)) == [name]
    assert s.missing_cells(name) == []
    spec = SweepSpec(sweep_id="resume", algorithm="mpl", experiments=[ExperimentRef(**ref)])
    assert plan(s, spec)  # units to run, not "no captured cell"


def test_a_unit_that_cannot_run_and_a_dead_scheduler_are_one_line_each(uwb_store, tmp_path):
    """Both were found inside the flow, after Prefect had started: a traceback and then the line."""
    from typer.testing import CliRunner

    from radarflow.cli.main import app

    p = tmp_path / "kind.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "kind", "algorithm": "hydra", "experiments": [{"name": "flow-uwb"}]}))
    r = CliRunner().invoke(app, ["sweep", "run", str(p), "--store", uwb_store])
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and lines == ["radarflow: error: hydra needs a fmcw experiment; 'flow-uwb' is 'uwb'"], r.output
    good = _spec(tmp_path, name="dead")
    for args in (["sweep", "run", str(good)], ["run", "mpl", "--experiment", "flow-uwb"]):
        r = CliRunner().invoke(app, [*args, "--store", uwb_store, "--scheduler", "tcp://127.0.0.1:1"])
        lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("running ")]
        assert r.exit_code == 2 and len(lines) == 1 and "--scheduler tcp://127.0.0.1:1: no dask scheduler answers" in lines[0], r.output


def test_a_stop_after_the_last_task_leaves_the_sweep_complete(tmp_path):
    from radarflow.flows.sweeps import mark_interrupted

    p = _spec(tmp_path, name="late")
    rec = tmp_path / "store" / "results" / "sweeps" / "late.json"
    rec.parent.mkdir(parents=True)
    for before, after in (("complete", "complete"), ("running", "interrupted")):
        rec.write_text(json.dumps({"status": before}))
        mark_interrupted(p, str(tmp_path / "store"))
        assert json.loads(rec.read_text())["status"] == after


def test_the_readme_sweep_spec_example_is_valid(tmp_path):
    import re

    readme = (Path(__file__).parents[2] / "README.md").read_text()
    block = re.search(r"every key:\n\n```yaml\n(.*?)```", readme, re.S).group(1)
    p = tmp_path / "readme.yaml"
    p.write_text(block)
    spec = load_spec(p)
    assert len(spec.param_sets()) == 4 and spec.experiments[1].set["snr_db"] == "25"
    from radarflow.flows.simulate import check_scenario

    check_scenario(spec.experiments[1].scenario, dict(spec.experiments[1].set))  # the scene file exists and parses


def test_a_scene_file_is_read_beside_the_spec(tmp_path, monkeypatch):
    import shutil

    lab = tmp_path / "lab"
    lab.mkdir()
    shutil.copy(Path(__file__).parents[2] / "docs" / "scenes" / "around-corner.yaml", lab / "room.yaml")
    p = lab / "s.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": "beside", "algorithm": "hydra",
                                 "experiments": [{"scenario": "hydra-scene", "set": {"scene": "room.yaml"}}]}))
    monkeypatch.chdir(tmp_path)  # not the spec's folder
    spec = load_spec(p)
    assert spec.experiments[0].set["scene"] == str((lab / "room.yaml").resolve())
    from radarflow.flows.sweeps import preflight

    preflight(Store(str(tmp_path / "store")), spec, p)


def test_the_record_keeps_where_earlier_experiments_came_from(uwb_store, tmp_path):
    from radarflow.flows.sweeps import _record

    spec = load_spec(_spec(tmp_path, name="prov"))
    rec = Path(uwb_store) / "results" / "sweeps" / "prov.json"
    rec.parent.mkdir(parents=True, exist_ok=True)
    old = {"scenario": "hydra-scene", "seed": 0, "set": {"scene": "a.yaml"}, "entry": 0}
    rec.write_text(json.dumps({"experiments": {"hydra-scene-s0-0badc0de": old}}))
    _record(Store(uwb_store), spec, [{"unit": {"experiment": "flow-uwb"}}], "complete")
    out = json.loads(rec.read_text())
    assert out["experiments"] == {"flow-uwb": {"entry": 0, "catalog": "flow-uwb"}}
    assert out["earlier_experiments"] == {"hydra-scene-s0-0badc0de": old}
