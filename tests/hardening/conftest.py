"""Fixtures of the hardening tests: a store that already holds one good experiment, snapshots, the CLI.

Every bad-input case starts from a private copy of one session-wide store
holding the good native UWB experiment ``good-uwb`` (built once with the real
ingest), so that "the store is unchanged byte for byte" is checked against a
store that has content, a ledger and a ``locks/`` folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

from radarflow.catalog.store import Store  # noqa: E402
from radarflow.cli.main import app  # noqa: E402

GOOD = "good-uwb"
RADARFLOW = Path(sys.executable).with_name("radarflow")


def tree_snapshot(root: str | os.PathLike) -> dict[str, bytes | None]:
    """Every entry below ``root``: file bytes, or None for a folder (a new empty folder counts as a change)."""
    root = Path(root)
    if not root.exists():
        return {}
    return {
        p.relative_to(root).as_posix(): (None if p.is_dir() else p.read_bytes()) for p in sorted(root.rglob("*"))
    }


@pytest.fixture(scope="session")
def good_manifest(tmp_path_factory) -> Path:
    """The manifest of ``good-uwb`` (a hand-built native export); the template store was ingested from it."""
    base = tmp_path_factory.mktemp("good")
    return write_native_experiment(base / "exp", spec_uwb(experiment=GOOD), GOOD)


@pytest.fixture(scope="session")
def good_store_template(good_manifest) -> Path:
    """A store holding ``good-uwb`` (4 cells), ingested once per session; never written to by tests."""
    root = good_manifest.parents[1] / "store"
    Store(root).ingest(good_manifest)
    return root


@pytest.fixture
def good_store(good_store_template, tmp_path) -> str:
    """A private copy of the one-good-experiment store (a path string, as ``--store`` takes it)."""
    root = tmp_path / "store"
    shutil.copytree(good_store_template, root, symlinks=True)
    return str(root)


@pytest.fixture
def snapshot() -> Callable[[str | os.PathLike], dict[str, bytes | None]]:
    return tree_snapshot


@pytest.fixture(scope="session")
def cli() -> Callable[..., Result]:
    """``cli("ingest", manifest, "--store", root)``: the real Typer app in-process (stderr kept apart)."""
    runner = CliRunner()

    def invoke(*args: str | os.PathLike) -> Result:
        return runner.invoke(app, [os.fspath(a) for a in args])

    return invoke


@pytest.fixture(scope="session")
def radarflow_exe() -> Path:
    """The installed ``radarflow`` console script of this venv."""
    if not RADARFLOW.is_file():
        pytest.fail(f"{RADARFLOW} is missing; install the package (make install)")
    return RADARFLOW


@pytest.fixture(scope="session")
def spawn(radarflow_exe) -> Callable[..., subprocess.Popen]:
    """Start ``radarflow <args>`` as a real subprocess (text pipes); the caller waits on it."""

    def start(*args: str | os.PathLike) -> subprocess.Popen:
        env = {k: v for k, v in os.environ.items() if k not in ("RADARFLOW_STORE", "RADARFLOW_FAULT")}
        return subprocess.Popen(
            [str(radarflow_exe), *(os.fspath(a) for a in args)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )

    return start
