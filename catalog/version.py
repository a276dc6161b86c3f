"""``code_version``: the package version plus the git revision (and ``-dirty``) from a checkout."""

from __future__ import annotations

import functools
import hashlib
import os
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

# the folders whose content is the package's code (pyproject's package-dir)
CODE_DIRS = ("ops", "flows", "catalog", "schemas", "cli")
CODE_VERSION_ENV = "RADARFLOW_CODE_VERSION"


def package_version() -> str:
    try:
        return version("radarflow")
    except PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
        return "0+unknown"


def _git(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=10)


def _dirty_hash(root: Path) -> str:
    """8 hex digits of sha256 over the uncommitted changes: ``git diff HEAD`` plus new untracked code files.

    SPEC section 4 marks an uncommitted tree ``-dirty`` only, so two different edits of one revision shared
    a ``code_version``, and so run keys: ``--resume`` then skipped a run computed by the other edit's code,
    and ``--code-version current`` pooled both (found by an outside review, 2026-12-21).  The hash tells
    them apart while keeping SPEC's ``-dirty`` marker: ``0.1.0+g1a2b3c4d5e6f-dirty.3f2a9c1e``.
    """
    h = hashlib.sha256(_git(root, "diff", "HEAD", "--no-ext-diff", "--binary").stdout)
    new = _git(root, "ls-files", "--others", "--exclude-standard", "-z", "--", *CODE_DIRS).stdout.split(b"\0")
    for rel in sorted(p for p in new if p):
        h.update(b"\0" + rel + b"\0")
        try:
            h.update((root / rel.decode()).read_bytes())
        except OSError:  # removed meanwhile
            pass
    return h.hexdigest()[:8]


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``"0.1.0"`` installed from a wheel; ``"0.1.0+g1a2b3c4d5e6f[-dirty.<8 hex>]"`` from a git checkout.

    Dirty means a tracked file differs from HEAD or a new, not ignored file sits in a code folder.
    ``RADARFLOW_CODE_VERSION``, when set, is used as is: a sweep sets it for its dask worker processes,
    so that all of one sweep's run keys carry the version its own process computed.
    """
    pinned = os.environ.get(CODE_VERSION_ENV)
    if pinned:
        return pinned
    root = Path(__file__).resolve().parent.parent
    try:
        rev = _git(root, "rev-parse", "--short=12", "HEAD")
        if rev.returncode != 0 or not (root / ".git").exists():
            return package_version()
        changed = _git(root, "status", "--porcelain", "--untracked-files=all", "--", ".").stdout.splitlines()
        code_new = [ln for ln in changed if ln.startswith(b"??") and ln[3:].split(b"/")[0].decode() in CODE_DIRS]
        dirty = any(not ln.startswith(b"??") for ln in changed) or bool(code_new)
        suffix = f"-dirty.{_dirty_hash(root)}" if dirty else ""
        return f"{package_version()}+g{rev.stdout.decode().strip()}{suffix}"
    except (OSError, subprocess.SubprocessError):
        return package_version()
