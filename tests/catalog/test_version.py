"""code_version tells two uncommitted edits of one revision apart."""

from __future__ import annotations

import subprocess

from radarflow.catalog.version import _dirty_hash, code_version


def _repo(tmp_path):
    root = tmp_path / "repo"
    (root / "ops").mkdir(parents=True)
    (root / "ops" / "a.py").write_text("x = 1\n")
    run = dict(cwd=root, check=True, capture_output=True)
    subprocess.run(["git", "init", "-q"], **run)
    subprocess.run(["git", "add", "."], **run)
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c"], **run)
    return root


def test_two_edits_of_one_revision_get_two_hashes(tmp_path):
    root = _repo(tmp_path)
    clean = _dirty_hash(root)
    (root / "ops" / "a.py").write_text("x = 2\n")
    first = _dirty_hash(root)
    (root / "ops" / "a.py").write_text("x = 3\n")
    second = _dirty_hash(root)
    assert len({clean, first, second}) == 3
    (root / "ops" / "a.py").write_text("x = 2\n")
    assert _dirty_hash(root) == first  # the same edit, the same hash
    (root / "ops" / "a.py").write_text("x = 1\n")
    (root / "ops" / "new.py").write_text("y = 1\n")  # a new module is code too
    with_new = _dirty_hash(root)
    assert with_new != clean
    (root / "notes.txt").write_text("not code\n")
    assert _dirty_hash(root) == with_new


def test_this_checkout_has_a_well_formed_code_version():
    v = code_version()
    assert v.startswith("0.") and ("+g" not in v or len(v.split("+g")[1].split("-")[0]) == 12)
    if "-dirty" in v:
        assert len(v.split("-dirty.")[1]) == 8


def test_a_pinned_code_version_is_used_as_is(monkeypatch):
    """A sweep pins its workers to its own process's code version (one sweep, one version)."""
    code_version.cache_clear()
    monkeypatch.setenv("RADARFLOW_CODE_VERSION", "0.1.0+gabc-dirty.12345678")
    try:
        assert code_version() == "0.1.0+gabc-dirty.12345678"
    finally:
        code_version.cache_clear()
