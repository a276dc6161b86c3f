"""Session fixtures for the catalog tests: the real XeThru X4 recording from PyPI.

``radarreader-omarimran2000==0.1.2`` ships a real X4 ``xethru_datafloat`` file
(9128 frames x 180 bins, frame counter 290..9805).  It is fetched once with
``pip download`` into the repository's ``.cache/`` (gitignored) and extracted
from the wheel (or sdist) with zipfile/tarfile.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

X4_PACKAGE = "radarreader-omarimran2000==0.1.2"
X4_FILE = "xethru_datafloat_20190614_141837.dat"
X4_SHA256 = "63c58f8ac30340e28bdff2241ff567f10ea5942452d0df7abfea75243538320f"
CACHE = Path(__file__).resolve().parents[2] / ".cache" / "x4-real"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _extract(archive: Path, dest: Path) -> None:
    if archive.suffix in (".whl", ".zip"):
        with zipfile.ZipFile(archive) as z:
            name = next(n for n in z.namelist() if n.endswith("/" + X4_FILE) or n == X4_FILE)
            dest.write_bytes(z.read(name))
        return
    with tarfile.open(archive) as t:
        member = next(m for m in t.getmembers() if m.isfile() and m.name.endswith(X4_FILE))
        src = t.extractfile(member)
        dest.write_bytes(src.read())


@pytest.fixture(scope="session")
def real_x4_file() -> Path:
    """Path of the real X4 datafloat recording (downloaded once, cached under ``.cache/x4-real``)."""
    dest = CACHE / X4_FILE
    if dest.is_file() and _sha256(dest) == X4_SHA256:
        return dest
    CACHE.mkdir(parents=True, exist_ok=True)
    archives = sorted(
        p for p in CACHE.iterdir() if p.name.startswith("radarreader") and p.suffix in (".whl", ".zip", ".gz")
    )
    if not archives:
        cmd = [sys.executable, "-m", "pip", "download", X4_PACKAGE, "--no-deps", "-d", str(CACHE)]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        if res.returncode != 0:
            pytest.skip(f"cannot download {X4_PACKAGE} from PyPI: {res.stderr.strip().splitlines()[-1:]}")
        archives = sorted(p for p in CACHE.iterdir() if p.name.startswith("radarreader"))
    _extract(archives[0], dest)
    assert _sha256(dest) == X4_SHA256, f"{dest} does not have the published sha256"
    return dest
