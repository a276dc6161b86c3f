"""Security basics (issue 9, item 5).

* Names that become folder and file names (experiment, radar, trial) are
  validated by regexes; cell keys built from valid names are plain file names.
* Paths cannot leave the manifest folder: ``../``, absolute paths and
  symlinks are refused (the store also checks every file a reader lists,
  option paths and symlinks inside capture folders included: see the corpus).
* YAML is read safely: ``!!python/object`` tags are refused in manifests and
  read as plain data (no code runs) in MulDar ``configs.yml``.
* The package source (parsed, not just grepped) has no ``eval``/``exec``, no
  pickle/marshal/shelve, no ``shell=True``, no ``os.system``/``os.popen``, no
  shell strings handed to ``subprocess``; every ``np.load`` passes
  ``allow_pickle=False``; every ``yaml.load`` uses a ``SafeLoader`` subclass.
* The Prefect server command binds 127.0.0.1 by default; the sweep's own
  LocalCluster has no dashboard; ``results query`` reaches files exactly as
  ``docs/hardening.md`` says.
"""

from __future__ import annotations

import ast
import importlib
import os
import re
import tomllib
from pathlib import Path

import pytest
import typer.main
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from radarflow.catalog.formats.muldar import load_config
from radarflow.catalog.store import cell_key
from radarflow.cli.main import app
from radarflow.schemas.manifest import EXPERIMENT_RE, RADAR_RE, TRIAL_RE, ManifestError, load_manifest, parse_manifest

ROOT = Path(__file__).resolve().parents[2]


def _package_dirs() -> dict[str, Path]:
    """Import package -> source folder, from pyproject's setuptools package-dir (the shipped tree)."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return {pkg: ROOT / folder for pkg, folder in cfg["tool"]["setuptools"]["package-dir"].items()}


def _sources() -> list[tuple[str, Path]]:
    out = []
    for pkg, folder in _package_dirs().items():
        for p in sorted(folder.glob("*.py")):  # each package's own modules; subpackages are listed separately
            out.append((f"{pkg}.{p.stem}" if p.stem != "__init__" else pkg, p))
    return out


SOURCES = _sources()


def _manifest(**over) -> dict:
    m = {
        "experiment": "ok-exp",
        "kind": "uwb",
        "radars": [{"name": "x4", "model": "xethru-x4m03", "poses": [{"x": 0, "y": 0, "yaw_deg": 90}]}],
        "captures": [{"radar": "x4", "pose": 0, "trial": "t000", "format": "xethru-datafloat", "path": "a.dat"}],
    }
    m.update(over)
    return m


# ----------------------------------------------------------------------------- names

BAD_EXPERIMENTS = ["../evil", "a/b", "a\\b", "Upper", "", "-lead", "_lead", ".", "..", ".hidden", "a b", "a\x00b",
                   "a" * 65, "ümlaut", "a:b", "a*"]
BAD_RADARS = ["../r", "r/x", "R", "", "r x", "r.x", "r\x00", "~r", "r\\x"]
BAD_TRIALS = ["../t", "t/x", "_t", "-t", "T", "", "t.x", "t x", ".."]


@pytest.mark.parametrize("name", BAD_EXPERIMENTS)
def test_bad_experiment_names_refused(name):
    with pytest.raises(ManifestError, match=r"^experiment: String should match pattern"):
        parse_manifest(_manifest(experiment=name))


@pytest.mark.parametrize("name", BAD_RADARS)
def test_bad_radar_names_refused(name):
    radars = [{"name": name, "model": "xethru-x4m03", "poses": [{"x": 0, "y": 0, "yaw_deg": 90}]}]
    caps = [{"radar": name, "pose": 0, "trial": "t000", "format": "xethru-datafloat", "path": "a.dat"}]
    with pytest.raises(ManifestError, match=r"radars\[0\]\.name: String should match pattern"):
        parse_manifest(_manifest(radars=radars, captures=caps))


@pytest.mark.parametrize("name", BAD_TRIALS)
def test_bad_trial_names_refused(name):
    caps = [{"radar": "x4", "pose": 0, "trial": name, "format": "xethru-datafloat", "path": "a.dat"}]
    with pytest.raises(ManifestError, match=r"captures\[0\]\.trial: String should match pattern"):
        parse_manifest(_manifest(captures=caps))


@pytest.mark.parametrize("orientation", [float("nan"), float("inf"), 361.0])
def test_non_finite_or_absurd_orientation_refused(orientation):
    caps = [{"radar": "x4", "pose": 0, "trial": "t000", "orientation_deg": orientation,
             "format": "xethru-datafloat", "path": "a.dat"}]
    with pytest.raises(ManifestError, match=r"captures\[0\]\.orientation_deg"):
        parse_manifest(_manifest(captures=caps))


def test_good_names_accepted():
    m = parse_manifest(_manifest(experiment="a" * 64))
    assert m.experiment == "a" * 64
    assert parse_manifest(_manifest(experiment="exp-1_b")).captures[0].trial == "t000"


@settings(max_examples=200, deadline=None)
@given(
    radar=st.from_regex(RADAR_RE, fullmatch=True),
    trial=st.from_regex(TRIAL_RE, fullmatch=True),
    pose=st.integers(0, 9_999),
    orientation=st.floats(-360, 360, allow_nan=False),
)
def test_cell_keys_of_valid_names_are_plain_file_names(radar, trial, pose, orientation):
    key = cell_key(radar, pose, orientation, trial)
    assert "/" not in key and "\\" not in key and "\x00" not in key
    assert not key.startswith(".") and key not in ("", ".", "..")
    assert Path(key).name == key


@settings(max_examples=100, deadline=None)
@given(name=st.from_regex(EXPERIMENT_RE, fullmatch=True))
def test_experiment_names_are_single_path_components(name):
    assert Path(name).name == name and name not in (".", "..") and not name.startswith(".")


# ----------------------------------------------------------------------------- paths


@pytest.mark.parametrize("path", ["../a.dat", "sub/../../a.dat", "/etc/passwd", "//etc/passwd", "sub/../../../x"])
def test_traversal_paths_refused(tmp_path, path):
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "sub").mkdir()
    p = tmp_path / "m" / "experiment.yaml"
    caps = [{"radar": "x4", "pose": 0, "trial": "t000", "format": "xethru-datafloat", "path": path}]
    p.write_text(yaml.safe_dump(_manifest(captures=caps)))
    with pytest.raises(ManifestError, match=r"captures\[0\]\.path: .* escapes the manifest folder"):
        load_manifest(p)


def test_symlink_out_refused_symlink_within_accepted(tmp_path):
    (tmp_path / "outside.dat").write_bytes(b"x")
    m = tmp_path / "m"
    (m / "data").mkdir(parents=True)
    (m / "data" / "real.dat").write_bytes(b"x")
    (m / "out.dat").symlink_to(tmp_path / "outside.dat")
    (m / "in.dat").symlink_to(m / "data" / "real.dat")
    p = m / "experiment.yaml"
    for path, ok in (("out.dat", False), ("in.dat", True), ("data/../data/real.dat", True)):
        caps = [{"radar": "x4", "pose": 0, "trial": "t000", "format": "xethru-datafloat", "path": path}]
        p.write_text(yaml.safe_dump(_manifest(captures=caps)))
        if ok:
            assert load_manifest(p).captures[0].path == path
        else:
            with pytest.raises(ManifestError, match="escapes the manifest folder"):
                load_manifest(p)


# ----------------------------------------------------------------------------- YAML


def test_manifest_python_tags_refused_and_run_nothing(tmp_path):
    marker = tmp_path / "pwned"
    p = tmp_path / "experiment.yaml"
    for tag in ("!!python/object/apply:os.system", "!!python/object/new:os.system", "!!python/name:os.system"):
        p.write_text(f"experiment: {tag} [\"touch {marker}\"]\nkind: uwb\n")
        with pytest.raises(ManifestError, match="not valid YAML"):
            load_manifest(p)
    assert not marker.exists()


def test_muldar_config_python_tags_are_plain_data(tmp_path):
    marker = tmp_path / "pwned"
    (tmp_path / "configs.yml").write_text(
        f"description: !!python/object/apply:os.system [\"touch {marker}\"]\npose: !!python/tuple [1, 2]\n"
    )
    data = load_config(tmp_path)
    assert data == {"description": [f"touch {marker}"], "pose": [1, 2]}
    assert not marker.exists()


# ----------------------------------------------------------------------------- the source tree

BANNED_CALLS = {"eval", "exec", "__import__"}
BANNED_MODULES = {"pickle", "cPickle", "_pickle", "marshal", "shelve", "dill", "cloudpickle"}
BANNED_ATTRS = {("os", "system"), ("os", "popen"), ("subprocess", "getoutput"), ("subprocess", "getstatusoutput")}
SUBPROCESS = {"run", "call", "check_call", "check_output", "Popen"}


def _dotted(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{_dotted(node.value)}.{node.attr}"
    return ""


def _problems(module: str, path: Path, root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    where = lambda n: f"{path.relative_to(root)}:{n.lineno}"  # noqa: E731
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [f"{where(node)}: import {a.name}" for a in node.names if a.name.split(".")[0] in BANNED_MODULES]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in BANNED_MODULES:
            out.append(f"{where(node)}: from {node.module} import")
        elif isinstance(node, ast.Call):
            name = _dotted(node.func)
            kw = {k.arg: k.value for k in node.keywords}
            if name in BANNED_CALLS:
                out.append(f"{where(node)}: {name}()")
            if tuple(name.rsplit(".", 1)) in BANNED_ATTRS:
                out.append(f"{where(node)}: {name}()")
            if "shell" in kw and not (isinstance(kw["shell"], ast.Constant) and kw["shell"].value is False):
                out.append(f"{where(node)}: {name}(shell=...)")
            if name.startswith("subprocess.") and name.split(".")[-1] in SUBPROCESS and node.args:
                arg = node.args[0]
                if isinstance(arg, (ast.JoinedStr, ast.BinOp)) or (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
                    out.append(f"{where(node)}: {name}() with a command string; pass an argument list")
            if name in ("np.load", "numpy.load"):
                ap = kw.get("allow_pickle")
                if not (isinstance(ap, ast.Constant) and ap.value is False):
                    out.append(f"{where(node)}: {name}() without allow_pickle=False")
            if name in ("yaml.unsafe_load", "yaml.full_load", "yaml.load_all", "yaml.unsafe_load_all"):
                out.append(f"{where(node)}: {name}()")
            if name == "yaml.load":
                loader = kw.get("Loader") or (node.args[1] if len(node.args) > 1 else None)
                cls = getattr(importlib.import_module(module), _dotted(loader), None) if loader is not None else None
                if cls is None:
                    cls = getattr(yaml, _dotted(loader).removeprefix("yaml."), None) if loader is not None else None
                if not (isinstance(cls, type) and issubclass(cls, yaml.SafeLoader)):
                    out.append(f"{where(node)}: yaml.load() without a SafeLoader (subclass)")
        elif isinstance(node, ast.Attribute) and node.attr in ("UnsafeLoader", "FullLoader", "Loader") and _dotted(node.value) == "yaml":
            out.append(f"{where(node)}: yaml.{node.attr}")
    return out


def test_source_tree_is_the_whole_package():
    folders = {p.parent for _, p in SOURCES}
    assert len(SOURCES) >= 30 and {ROOT / "catalog", ROOT / "catalog" / "formats", ROOT / "cli"} <= folders


def test_source_tree_has_no_code_execution_or_pickle():
    problems = [msg for module, path in SOURCES for msg in _problems(module, path)]
    assert problems == []


def test_scanner_catches_what_it_bans(tmp_path):
    """The scanner itself works: a file with every banned construct yields one problem each."""
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import os, pickle, subprocess, yaml\nimport numpy as np\nfrom marshal import loads\n"
        "eval('1')\nexec('x = 1')\nos.system('ls')\nos.popen('ls')\n"
        "subprocess.run('ls ' + x, shell=True)\nsubprocess.call(f'rm {x}')\n"
        "np.load('a.npy')\nnp.load('a.npy', allow_pickle=True)\n"
        "yaml.load(s, Loader=yaml.Loader)\nyaml.unsafe_load(s)\nyaml.full_load(s)\n"
    )
    found = _problems("radarflow.catalog", bad, root=tmp_path)
    joined = "\n".join(found)
    for want in ("import pickle", "from marshal", "eval()", "exec()", "os.system()", "os.popen()", "shell=...",
                 "subprocess.run() with a command string", "subprocess.call() with a command string",
                 "np.load() without allow_pickle=False", "yaml.Loader", "yaml.unsafe_load()", "yaml.full_load()",
                 "yaml.load() without a SafeLoader"):
        assert want in joined, want
    assert len(found) == 15, joined


def test_every_text_line_is_clean_too():
    """A plain grep as well (catches what the AST walk could miss, such as getattr tricks in strings)."""
    pattern = re.compile(r"shell\s*=\s*True|os\.system\(|\bpickle\b|allow_pickle\s*=\s*True|yaml\.unsafe_load")
    hits = [f"{p.relative_to(ROOT)}:{i}" for _, p in SOURCES for i, line in enumerate(p.read_text().splitlines(), 1)
            if pattern.search(line)]
    assert hits == []


# ----------------------------------------------------------------------------- servers, queries


def test_prefect_server_defaults_to_loopback():
    group = typer.main.get_command(app)
    start = group.commands["server"].commands["start"]
    host = next(p for p in start.params if p.name == "host")
    assert host.default == "127.0.0.1"
    from radarflow.cli import cmd_sweep

    assert cmd_sweep.DEFAULT_API.startswith("http://127.0.0.1:")


@pytest.mark.parametrize("processes", [False, True])
def test_the_sweeps_own_cluster_listens_on_loopback_only(processes):
    """Every listening socket of the sweep's LocalCluster (scheduler, workers, their HTTP servers) is on
    127.0.0.1: with ``dashboard_address=None`` the in-process cluster had bound 0.0.0.0:8787."""
    import psutil

    from radarflow.flows.sweeps import local_cluster

    before = {c.laddr for c in psutil.net_connections("inet") if c.status == psutil.CONN_LISTEN}
    cluster = local_cluster(processes)
    try:
        pids = {os.getpid()} | {p.pid for p in psutil.Process().children(recursive=True)}
        new = [c.laddr for c in psutil.net_connections("inet")
               if c.status == psutil.CONN_LISTEN and c.pid in pids and c.laddr not in before]
    finally:
        cluster.close()
    assert len(new) >= 3 and all(a.ip == "127.0.0.1" for a in new), new


def test_results_query_reach_matches_the_docs(tmp_path, cli):
    """DuckDB SQL in ``results query`` runs with the user's permissions: it can write and read files.

    This is documented (docs/hardening.md) rather than sandboxed; the test keeps the two in step.
    """
    target = tmp_path / "written-by-sql.csv"
    r = cli("results", "query", f"COPY (SELECT 42 AS x) TO '{target}' (HEADER)", "--store", tmp_path / "s")
    assert r.exit_code == 0, r.output
    assert target.read_text().split() == ["x", "42"]
    r = cli("results", "query", f"SELECT x FROM read_csv('{target}')", "--store", tmp_path / "s", "--json")
    assert r.exit_code == 0 and '"x": 42' in r.stdout
    doc = (ROOT / "docs" / "hardening.md").read_text()
    assert "results query" in doc and "read and write files" in doc
