"""Usage errors (unknown command or option, bad or missing value) are one line on stderr and exit 2 (SPEC 5)."""

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from radarflow.cli.main import app

runner = CliRunner()


@pytest.mark.parametrize(("args", "line"), [
    (["run", "foo", "--experiment", "X"],
     "radarflow: error: Invalid value for 'algorithm': Value error, 'foo' is not one of 'hydra', 'mpl', 'muldar' "
     "(see radarflow run --help)"),
    (["reproduce", "nope"],
     "radarflow: error: Invalid value for 'algorithm': Value error, 'nope' is not one of 'hydra', 'mpl', 'muldar' "
     "(see radarflow reproduce --help)"),
    (["run", "hydra", "--experiment", "X", "--bogus"], "radarflow: error: No such option: --bogus (see radarflow run --help)"),
    (["plot", "cdf"], "radarflow: error: Missing option '--algorithm' / '-a' (see radarflow plot cdf --help)"),
    (["results", "summary", "--sweep-id"],
     "radarflow: error: Option '--sweep-id' requires an argument (see radarflow results summary --help)"),
    (["bogus"], "radarflow: error: No such command 'bogus' (see radarflow --help)"),
    (["catalog", "show"], "radarflow: error: Missing argument 'experiment' (see radarflow catalog show --help)"),
])
def test_usage_error_is_one_line_exit_2(args, line):
    r = runner.invoke(app, args)
    assert r.exit_code == 2
    assert r.stderr == line + "\n" and r.stdout == ""


def test_help_and_no_arguments_still_print_the_help():
    r = runner.invoke(app, ["run", "--help"])
    assert r.exit_code == 0 and "--experiment" in r.stdout and "--list-params" in r.stdout and r.stderr == ""
    r = runner.invoke(app, ["results"])  # a group without a command: its help, as before
    assert r.exit_code == 2 and "summary" in r.stdout and r.stderr == ""
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and "typer" in r.stdout


def test_flags_show_no_value_type_in_the_help():
    r = runner.invoke(app, ["simulate", "--help"], terminal_width=120)
    assert r.exit_code == 0
    flags = [ln for ln in r.stdout.splitlines() if "--json" in ln or "--list " in ln]
    assert len(flags) == 2 and not any("<bool>" in ln for ln in flags), flags
    assert "<int>" in r.stdout and "<path>" in r.stdout  # options that take a value keep their type


def test_usage_errors_in_a_real_subprocess(tmp_path):
    exe = Path(sys.executable).parent / "radarflow"
    for args, want in ((["run", "hydra", "--experiment", "X", "--bogus"], "No such option: --bogus (see radarflow run --help)"),
                       (["reproduce", "nope"], "'nope' is not one of 'hydra', 'mpl', 'muldar'")):
        r = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1 and want in r.stderr, r.stderr
    # an expected error inside a command and a clean run keep their exit codes
    r = subprocess.run([str(exe), "catalog", "list", "--store", str(tmp_path / "s"), "--json"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "[]"
    r = subprocess.run([str(exe), "catalog", "show", "nope", "--store", str(tmp_path / "s")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no experiment 'nope'" in r.stderr
