import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from radarflow.cli.main import app

sys.path.insert(0, str(Path(__file__).parents[1] / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

runner = CliRunner()


def test_ingest_list_show_export_delete(tmp_path, store_root):
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "cli-exp")
    r = runner.invoke(app, ["ingest", str(m), "--store", store_root, "--json"])
    assert r.exit_code == 0, r.output
    assert len(json.loads(r.stdout)["written"]) == 4
    r = runner.invoke(app, ["ingest", str(m), "--store", store_root])
    assert r.exit_code == 0 and "nothing to do" in r.stdout
    r = runner.invoke(app, ["catalog", "list", "--store", store_root, "--json"])
    assert json.loads(r.stdout) == [{"experiment": "cli-exp", "kind": "uwb", "captured": 4, "cells": 4}]
    r = runner.invoke(app, ["catalog", "show", "cli-exp", "--store", store_root, "--json"])
    info = json.loads(r.stdout)
    assert info["dims"]["range_bin"] == 30 and info["n_captured"] == 4
    r = runner.invoke(app, ["export", "cli-exp", "--out", str(tmp_path / "x.zip"), "--store", store_root])
    assert r.exit_code == 0 and (tmp_path / "x.zip").exists()
    # No terminal to confirm on (CliRunner's stdin): one line, exit 2, nothing deleted.
    r = runner.invoke(app, ["catalog", "delete", "cli-exp", "--store", store_root])
    assert r.exit_code == 2 and r.stderr.strip() == (
        "radarflow: error: catalog delete: no terminal to confirm on; pass --yes to delete 'cli-exp'")
    r = runner.invoke(app, ["catalog", "delete", "no-such", "--store", store_root])
    assert r.exit_code == 2 and "no experiment 'no-such'" in r.stderr and "experiments: cli-exp" in r.stderr
    r = runner.invoke(app, ["catalog", "delete", "cli-exp", "--yes", "--store", store_root])
    assert r.exit_code == 0
    r = runner.invoke(app, ["catalog", "list", "--store", store_root, "--json"])
    assert json.loads(r.stdout) == []


def test_store_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("RADARFLOW_STORE", str(tmp_path / "envstore"))
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "env-exp")
    assert runner.invoke(app, ["ingest", str(m)]).exit_code == 0
    assert (tmp_path / "envstore" / "experiments" / "env-exp").exists()


def test_bad_manifest_exit_2_one_line(tmp_path, store_root):
    p = tmp_path / "experiment.yaml"
    p.write_text("experiment: ok\nkind: uwb\nradars: []\ncaptures: [{radar: u, pose: 0, trial: t, format: xethru-datafloat, path: a.dat}]\n")
    r = runner.invoke(app, ["ingest", str(p), "--store", store_root])
    assert r.exit_code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "captures[0].radar: unknown radar 'u'" in lines[0]
    assert "Traceback" not in r.output
    assert not Path(store_root).exists()


def test_many_problems_read_as_one_short_line_and_json_lists_them_all(tmp_path, store_root):
    caps = ", ".join(f"{{radar: u, pose: 0, trial: t{k}, format: xethru-datafloat, path: a{k}.dat}}" for k in range(6))
    p = tmp_path / "experiment.yaml"
    p.write_text("experiment: ok\nkind: uwb\nradars: []\ncaptures: [" + caps + "]\n")
    r = runner.invoke(app, ["ingest", str(p), "--store", store_root, "--json"])
    assert r.exit_code == 2
    (line,) = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert line.count("unknown radar 'u'") == 3 and line.endswith("; and 3 more problem(s) (--json lists them all)")
    out = json.loads(r.stdout)
    assert out["error"] == line.removeprefix("radarflow: error: ")
    assert [e.split(":")[0] for e in out["problems"]] == [f"captures[{k}].radar" for k in range(6)]
    assert not Path(store_root).exists()


def test_unknown_experiment_exit_2(store_root):
    r = runner.invoke(app, ["catalog", "show", "nope", "--store", store_root])
    assert r.exit_code == 2 and "no experiment 'nope'" in r.stderr


@pytest.mark.parametrize("args", [["--experiment", "nope"], ["--experiment", "nope", "--param", "cfar_window=4"]])
def test_run_with_bad_input_prints_its_one_error_line_only(store_root, args):
    """The progress line comes after the validation, so a bad input leaves one line on stderr."""
    r = runner.invoke(app, ["run", "hydra", *args, "--store", store_root])
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1 and lines[0].startswith("radarflow: error: --param" if len(args) > 2
                                                                         else "radarflow: error: no experiment 'nope'")


def test_version_lists_dependencies():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and "zarr" in r.stdout and "prefect" in r.stdout


def test_real_subprocess(tmp_path, store_root):
    m = write_native_experiment(tmp_path / "e", spec_uwb(), "sub-exp")
    exe = Path(sys.executable).parent / "radarflow"
    r = subprocess.run([str(exe), "ingest", str(m), "--store", store_root, "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe), "catalog", "show", "sub-exp", "--store", store_root, "--json"], capture_output=True, text=True, timeout=120)
    assert json.loads(r.stdout)["n_captured"] == 4
    r = subprocess.run([str(exe), "ingest", str(tmp_path / "missing.yaml"), "--store", store_root], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "cannot read manifest" in r.stderr
    r = subprocess.run([str(exe), "ingest", str(tmp_path / "missing.yaml"), "--store", store_root, "--debug"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "Traceback" in r.stderr


def test_manifest_init_and_plot_capture(tmp_path, store_root):
    import numpy as np

    from radarflow.catalog.formats.xethru import write_xethru_datafloat

    folder = tmp_path / "rec"
    folder.mkdir()
    rng = np.random.default_rng(0)
    frames = (rng.standard_normal((60, 30)) + 1j * rng.standard_normal((60, 30))).astype("complex64")
    write_xethru_datafloat(folder / "xethru_datafloat_20260101_000000.dat", frames, frame_counter=np.arange(60) + 5)
    r = runner.invoke(app, ["manifest", "init", str(folder), "--json"])
    assert r.exit_code == 0, r.output
    gaps = json.loads(r.stdout)["gaps"]
    assert gaps and (folder / "experiment.yaml").exists()
    assert runner.invoke(app, ["manifest", "init", str(folder)]).exit_code == 2  # no silent overwrite
    text = (folder / "experiment.yaml").read_text()
    r = runner.invoke(app, ["ingest", str(folder / "experiment.yaml"), "--store", store_root])
    assert r.exit_code == 2 and ("FILL_ME" in r.stderr or "fps" in r.stderr), r.stderr  # the gaps must be filled first
    assert "FILL_ME" in text
    ds = spec_uwb()
    m = write_native_experiment(tmp_path / "e", ds, "plot-exp")
    assert runner.invoke(app, ["ingest", str(m), "--store", store_root]).exit_code == 0
    r = runner.invoke(app, ["plot", "capture", "--experiment", "plot-exp", "--pose", "1", "--store", store_root, "--out", str(tmp_path / "png")])
    assert r.exit_code == 0, r.output
    png = Path(r.stdout.strip())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = runner.invoke(app, ["plot", "capture", "--experiment", "plot-exp", "--trial", "nope", "--store", store_root])
    assert r.exit_code == 2 and "trial 'nope'" in r.stderr


def test_simulate_bad_scene_file_exit_2_one_line(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text("trials: {t000: [{id: h, kind: human, x: 1, y: 2, material: gold}]}\n")
    r = runner.invoke(app, ["simulate", "hydra-scene", "--set", f"scene={p}", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "scene.yaml: trials.t000[0].material: 'gold' is not a simulator material" in lines[0]
    assert "Traceback" not in r.output and not (tmp_path / "o").exists()


def test_results_summary_counts_undefined_rows_instead_of_dropping_them(tmp_path):
    from radarflow.catalog import results as rs
    from radarflow.catalog.storage import Location

    loc = Location.parse(str(tmp_path / "store"))
    base = {"experiment": "e", "trial": "t0", "algorithm": "hydra", "variant": "single-bounce", "unit": "",
            "sweep_id": "adhoc", "params_json": "{}", "code_version": "x", "data_version": "d"}
    for key, prec in (("0" * 16, 0.5), ("1" * 16, float("nan")), ("2" * 16, 1.0)):
        rows = [dict(base, run_key=key, metric="precision_0p3", value=prec, target_id=None)]
        rs.write_part(loc, "metrics", rows, sweep_id="adhoc", algorithm="hydra", run_key=key)
    rows = [dict(base, run_key="3" * 16, variant="double-bounce", metric="precision_0p3", value=float("nan"), target_id=None)]
    rs.write_part(loc, "metrics", rows, sweep_id="adhoc", algorithm="hydra", run_key="3" * 16)
    for key, err, params in (("4" * 16, 0.2, "{}"), ("5" * 16, float("inf"), "{}"), ("6" * 16, 0.4, '{"cap": 3}')):
        rows = [dict(base, run_key=key, metric="localization_error", value=err, unit="m", target_id="h1", params_json=params)]
        rs.write_part(loc, "metrics", rows, sweep_id="adhoc", algorithm="hydra", run_key=key)
    r = runner.invoke(app, ["results", "summary", "--store", str(tmp_path / "store"), "--json"])
    assert r.exit_code == 0, r.output
    got = {(row["variant"], row["metric"]): (row["n"], row["infinite"], row["undefined"], row["median"])
           for row in json.loads(r.stdout)}
    assert got == {("single-bounce", "precision_0p3"): (2, 0, 1, 0.75), ("double-bounce", "precision_0p3"): (0, 0, 1, None),
                   ("single-bounce", "localization_error"): (3, 1, 0, 0.4)}  # a miss (inf) counts: median 0.4, not 0.3
    r = runner.invoke(app, ["results", "summary", "--store", str(tmp_path / "store"), "--json", "--by-params"])
    got = {row["params_json"]: row["median"] for row in json.loads(r.stdout) if row["metric"] == "localization_error"}
    assert got == {"{}": float("inf"), '{"cap": 3}': 0.4}


def test_run_list_params_prints_every_parameter_with_its_default():
    from radarflow.flows.runs import algorithm

    r = runner.invoke(app, ["run", "mpl", "--list-params", "--json"])
    assert r.exit_code == 0, r.output
    rows = {row["name"]: row for row in json.loads(r.stdout)}
    assert set(rows) == set(algorithm("mpl").params_cls().model_fields)
    assert rows["sigma_i_m"]["default"] == 0.05 and "ring width" in rows["sigma_i_m"]["description"]
    r = runner.invoke(app, ["run", "hydra", "--list-params"])
    assert r.exit_code == 0 and "\ncap=6  # at most" in r.stdout and 'method="fast"' in r.stdout
    r = runner.invoke(app, ["run", "hydra"])
    assert r.exit_code == 2 and "give --experiment NAME" in r.stderr


def test_prefect_home_with_missing_parents_is_created(tmp_path, monkeypatch):
    """``make demo`` in a fresh clone sets PREFECT_HOME=.cache/prefect, whose parent does not exist yet;
    Prefect creates its home without parents and its ephemeral server then failed to start."""
    from radarflow.flows import prefect_offline_defaults

    home = tmp_path / "fresh-clone" / ".cache" / "prefect"
    monkeypatch.setenv("PREFECT_HOME", str(home))
    prefect_offline_defaults()
    assert home.is_dir()


def test_a_bad_cron_and_a_taken_port_are_one_line_each(tmp_path):
    import socket

    r = runner.invoke(app, ["sweep", "schedule", str(tmp_path / "s.yaml"), "--cron", "every night"])
    assert r.exit_code == 2 and r.stderr.strip() == (
        "radarflow: error: --cron 'every night' is not a cron expression; give 5 fields, minute hour day month "
        "weekday, e.g. '0 2 * * *' (nightly at 02:00)")
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        r = runner.invoke(app, ["server", "start", "--port", str(port)])
    assert r.exit_code == 2 and f"cannot listen on 127.0.0.1:{port}" in r.stderr and "--port" in r.stderr


def test_simulate_with_store_ingests_and_refusals_leave_the_store_untouched(tmp_path):
    store = tmp_path / "store"
    small = ["--set", "frames=1", "--set", "chirps=2", "--set", "max_order=1"]
    r = runner.invoke(app, ["simulate", "hydra-fig11", "--out", str(tmp_path / "raw"), *small, "--store", str(store), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["experiment"] == "hydra-fig11" and len(out["written"]) == 1
    r = runner.invoke(app, ["catalog", "list", "--store", str(store), "--json"])
    assert "hydra-fig11" in r.stdout
    bad = tmp_path / "store2"
    r = runner.invoke(app, ["simulate", "hydra-fig11", "--out", str(tmp_path / "raw2"), "--set", "colour=red", "--store", str(bad)])
    assert r.exit_code == 2 and not bad.exists()
