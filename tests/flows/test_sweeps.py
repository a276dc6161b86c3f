import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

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
    with pytest.raises(ValueError, match="--param nope"):
        load_spec(p)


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
    with pytest.raises(ValueError, match="--param nope"):
        load_spec(p)


def _rows(store):
    cols, rows = rs.query(Location.parse(store), "SELECT run_key, metric, target_id, value FROM metrics WHERE metric != 'seconds' ORDER BY ALL")
    return [tuple(None if isinstance(v, float) and v != v else v for v in r) for r in rows]  # NaN -> None: comparable


def test_sweep_runs_on_dask_and_resumes(uwb_store, tmp_path):
    p = _spec(tmp_path)
    out = run_sweep(p, uwb_store, progress=False)
    # 2 trials x (2 x 2) parameter sets
    assert out == {"sweep_id": "s1", "tasks": 8, "computed": 8, "skipped": 0}
    rows = _rows(uwb_store)
    keys = [(r[0], r[1], r[2]) for r in rows]
    assert len(keys) == len(set(keys)) and len({r[0] for r in rows}) == 16  # 8 tasks x 2 variants
    again = run_sweep(p, uwb_store, progress=False)
    assert again["skipped"] == 8 and _rows(uwb_store) == rows
    rec = json.loads((Path(uwb_store) / "results" / "sweeps" / "s1.json").read_text())
    assert rec["status"] == "complete" and rec["spec"]["sweep_id"] == "s1" and "flow-uwb" in rec["data_versions"]


def test_sigkilled_sweep_rerun_matches_uninterrupted(uwb_store, tmp_path):
    p = _spec(tmp_path, name="killed")
    env = {**os.environ}
    proc = subprocess.Popen([RADARFLOW, "sweep", "run", str(p), "--store", uwb_store, "--json"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    metrics_dir = Path(uwb_store) / "results" / "metrics" / "sweep_id=killed"
    deadline = time.time() + 240
    while time.time() < deadline and len(list(metrics_dir.rglob("*.parquet"))) < 3:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the CLI process and its dask workers
    proc.wait()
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
