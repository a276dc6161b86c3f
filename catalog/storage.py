"""Where a store lives: local folders (the embedded default) or fsspec URLs.

Only this module and :mod:`radarflow.catalog.store` know paths.  A store root
is resolved as ``--store`` > ``RADARFLOW_STORE`` > ``./radarflow-data``; the
environment is read by the CLI (the edge), which passes the result here.
"""

from __future__ import annotations

import json
import os
import posixpath
import uuid
from dataclasses import dataclass
from typing import Any

import fsspec
import zarr
from fsspec.implementations.local import LocalFileSystem

DEFAULT_STORE = "./radarflow-data"


@dataclass(frozen=True)
class Location:
    """A store root: an fsspec filesystem plus a root path on it."""

    url: str
    fs: Any
    root: str

    @classmethod
    def parse(cls, url: str | os.PathLike) -> Location:
        url = os.fspath(url)
        if "://" not in url:
            url = os.path.abspath(url)
        fs, root = fsspec.core.url_to_fs(url)
        return cls(url, fs, root.rstrip("/") or "/")

    @property
    def is_local(self) -> bool:
        return isinstance(self.fs, LocalFileSystem)

    def path(self, *parts: str) -> str:
        return posixpath.join(self.root, *parts)

    def url_of(self, *parts: str) -> str:
        """A URL/path for ``parts`` that zarr, xarray and DuckDB accept."""
        if self.is_local:
            return os.path.join(self.root, *parts)
        proto = self.fs.protocol if isinstance(self.fs.protocol, str) else self.fs.protocol[0]
        return f"{proto}://{self.path(*parts).lstrip('/')}" if proto == "memory" else f"{proto}://{self.path(*parts)}"

    def zarr_store(self, *parts: str, read_only: bool = False):
        """A zarr v3 store object for the group at ``parts``."""
        if self.is_local:
            return zarr.storage.LocalStore(self.path(*parts), read_only=read_only)
        return zarr.storage.FsspecStore.from_url(self.url_of(*parts), read_only=read_only)

    # --- small JSON documents (ledger, layout) ------------------------------------------
    def exists(self, *parts: str) -> bool:
        return self.fs.exists(self.path(*parts))

    def read_json(self, *parts: str) -> Any:
        with self.fs.open(self.path(*parts), "r") as f:
            return json.load(f)

    def write_json(self, obj: Any, *parts: str) -> None:
        """Write JSON atomically: a unique temporary name, then a rename (a copy on object stores)."""
        self.write_bytes(json.dumps(obj, indent=1, sort_keys=True).encode(), *parts)

    def write_bytes(self, data: bytes, *parts: str) -> None:
        target = self.path(*parts)
        parent = posixpath.dirname(target)
        self.fs.makedirs(parent, exist_ok=True)
        if self.is_local:
            tmp = f"{target}.tmp-{uuid.uuid4().hex[:12]}"
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, target)
        else:  # object stores: a single PUT is atomic
            self.fs.pipe_file(target, data)

    def remove(self, *parts: str) -> None:
        p = self.path(*parts)
        if self.fs.exists(p):
            self.fs.rm(p, recursive=True)

    def listdir(self, *parts: str) -> list[str]:
        p = self.path(*parts)
        if not self.fs.exists(p):
            return []
        return sorted(posixpath.basename(e.rstrip("/")) for e in self.fs.ls(p, detail=False))
