"""``results summary`` and ``plot cdf`` on a synthetic results store: NaN, unknown names, code versions, parameters."""

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from radarflow.catalog import results as rs
from radarflow.catalog.storage import Location
from radarflow.cli.main import app

runner = CliRunner()
BASE = {"experiment": "E", "trial": "t0", "variant": "single-bounce", "unit": "m", "data_version": "d",
        "metric": "localization_error"}
HYDRA = {"cap": 6, "cfar_window": 17, "method": "fast"}


def _write(loc, key, sweep, alg, values, *, code="cur", params=None, **extra):
    rows = [dict(BASE, run_key=key, sweep_id=sweep, algorithm=alg, code_version=code, value=v, target_id=f"h{i}",
                 params_json=json.dumps(params or {}, sort_keys=True), **extra) for i, v in enumerate(values)]
    rs.write_part(loc, "metrics", rows, sweep_id=sweep, algorithm=alg, run_key=key)


@pytest.fixture
def store(tmp_path, monkeypatch) -> str:
    import radarflow.catalog.version as version

    monkeypatch.setattr(version, "code_version", lambda: "cur")  # `--code-version current`
    root = str(tmp_path / "store")
    loc = Location.parse(root)
    _write(loc, "1" * 16, "adhoc", "hydra", [0.1, 0.3], params=HYDRA)
    _write(loc, "2" * 16, "adhoc", "hydra", [0.2, 0.4], params=dict(HYDRA, cap=3))
    _write(loc, "3" * 16, "lab-beams", "hydra", [0.5], params=HYDRA, code="old")
    _write(loc, "4" * 16, "adhoc", "mpl", [1.0], params={"sigma_i_m": 0.05}, variant="mpl", metric="chamfer")
    # NaN and 0.0 in one file: pyarrow's row-group statistics then say min = max = 0 (duckdb/duckdb#25521)
    _write(loc, "5" * 16, "adhoc", "hydra", [math.nan] * 7 + [0.0] * 3, params=HYDRA, metric="precision_0p3", unit="1")
    return root


def _err(r) -> str:
    assert r.exit_code == 2, r.output
    (line,) = r.stderr.splitlines()
    return line.removeprefix("radarflow: error: ")


def test_summary_counts_nan_rows_as_undefined(store):
    r = runner.invoke(app, ["results", "summary", "-e", "E", "--store", store, "--json"])
    assert r.exit_code == 0, r.output
    (prec,) = [row for row in json.loads(r.stdout) if row["metric"] == "precision_0p3"]
    assert (prec["n"], prec["undefined"], prec["median"], prec["mean"]) == (3, 7, 0.0, 0.0)
    r = runner.invoke(app, ["results", "query", "SELECT value FROM metrics WHERE isnan(value)", "--store", store, "--json"])
    assert len(json.loads(r.stdout)) == 7


def test_summary_unknown_sweep_id_or_experiment_is_an_error(store):
    r = runner.invoke(app, ["results", "summary", "--sweep-id", "nosuch", "--store", store])
    assert _err(r) == "no metrics row has sweep_id 'nosuch'; known: adhoc, lab-beams"
    r = runner.invoke(app, ["results", "summary", "--sweep-id", "lab-beamz", "--store", store])
    assert _err(r) == "no metrics row has sweep_id 'lab-beamz' (closest: 'lab-beams'); known: adhoc, lab-beams"
    r = runner.invoke(app, ["results", "summary", "-e", "F", "--store", store])
    assert _err(r).startswith("no metrics row has experiment 'F'; known: E")
    # a code version without runs is an empty answer, not an error
    r = runner.invoke(app, ["results", "summary", "--code-version", "0.0.0+older", "--store", store, "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout) == []
    r = runner.invoke(app, ["results", "summary", "--code-version", "current", "--sweep-id", "lab-beams", "--store", store,
                            "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout) == []  # its one run is of code "old"


def test_summary_by_params_shows_only_the_parameters_that_differ(store):
    r = runner.invoke(app, ["results", "summary", "--by-params", "--sweep-id", "adhoc", "--store", store])
    assert r.exit_code == 0, r.output
    header, _, *lines = r.stdout.splitlines()
    assert header.split()[:6] == ["experiment", "algorithm", "variant", "metric", "unit", "params"]
    assert "params_json" not in r.stdout and "cfar_window" not in r.stdout and "method" not in r.stdout
    loc_err = [ln.split() for ln in lines if "localization_error" in ln]
    assert sorted(row[5] for row in loc_err) == ["cap=3", "cap=6"]
    assert [ln.split()[5:7] for ln in lines if "mpl" in ln] == [["(all", "equal)"]]  # one MPL parameter set
    r = runner.invoke(app, ["results", "summary", "--by-params", "--sweep-id", "adhoc", "--store", store, "--json"])
    got = {row["params_json"] for row in json.loads(r.stdout) if row["metric"] == "localization_error"}
    assert got == {json.dumps(HYDRA, sort_keys=True), json.dumps(dict(HYDRA, cap=3), sort_keys=True)}  # complete


def _cdf(store, tmp_path, *args):
    return runner.invoke(app, ["plot", "cdf", *args, "--store", store, "--out", str(tmp_path / "png")])


def test_plot_cdf_unknown_algorithm_metric_and_sweep_id(store, tmp_path):
    assert _err(_cdf(store, tmp_path, "--algorithm", "nope")) == "unknown algorithm 'nope'; valid: hydra, mpl, muldar"
    assert _err(_cdf(store, tmp_path, "-a", "hydra", "--metric", "localisation_error")) == (
        "unknown metric 'localisation_error' (closest: 'localization_error'); valid: localization_error, chamfer, "
        "chamfer_sq, detections, precision_0p3, recall_0p3, seconds")
    assert _err(_cdf(store, tmp_path, "-a", "hydra", "--sweep-id", "lab-beamz")) == (
        "no metrics row has sweep_id 'lab-beamz' (closest: 'lab-beams'); known: adhoc, lab-beams")
    assert _err(_cdf(store, tmp_path, "-a", "muldar")) == (
        "no finite 'chamfer_sq' values for muldar; run it first (radarflow run muldar ...)")


def test_plot_cdf_code_version_as_in_summary(store, tmp_path):
    r = _cdf(store, tmp_path, "-a", "hydra", "--sweep-id", "lab-beams", "--code-version", "current", "--json")
    assert _err(r) == ("no finite 'localization_error' values for hydra with sweep_id 'lab-beams', code_version 'cur'; "
                       "run it first (radarflow run hydra ...)")
    for version in ("current", "cur"):
        r = _cdf(store, tmp_path, "-a", "hydra", "--code-version", version, "--json")
        assert r.exit_code == 0, r.output
        assert Path(json.loads(r.stdout)).read_bytes()[:4] == b"\x89PNG"
    r = _cdf(store, tmp_path, "-a", "hydra", "--sweep-id", "lab-beams", "--code-version", "old")
    assert r.exit_code == 0, r.output
