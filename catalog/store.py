"""The radarflow store (SPEC section 3): experiments as zarr v3 groups, an ingest ledger, products.

Layout under the store root (local folder or fsspec URL)::

    experiments/<name>/            zarr v3 group: the SPEC section 3 Dataset
    experiments/<name>/products/<algorithm>/<run_key>/   derived maps (zarr groups)
    ledger/<name>/layout.json      written once the template is complete
    ledger/<name>/cells/<cell>.json  one per ingested cell: sources (size, mtime, sha256)
    locks/<name>.lock              local stores only: one ingest of an experiment at a time
    tmp/products/                  local stores only: products being written (moved into place when complete)
    results/<table>/sweep_id=.../algorithm=.../part-<run_key>.parquet

Ingest protocol (atomic per capture cell, idempotent):

1. validate the manifest and probe every capture (headers, sizes) - nothing is
   written if anything is wrong;
2. write the template (metadata, coordinates and per-radar constants;
   ``iq`` filled with NaN) and then ``layout.json``;
3. per cell: chunk-aligned writes of ``iq`` (a cell owns whole chunks), the
   per-cell variables, the ledger entry, and last ``captured = True``.

A process killed anywhere leaves a store that opens and lists only complete
cells; a rerun skips cells whose ledger entry matches their sources and
finishes the rest.  ``overwrite=True`` is the only way to replace data.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import json
import os
import shutil
import threading
import time
import warnings
import zipfile
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import dask.array as da
import numpy as np
import xarray as xr
import zarr

from radarflow.catalog.formats import reader_for
from radarflow.catalog.formats.base import FmcwPart, FormatError, UwbPart
from radarflow.catalog.plausible import (
    element_count_errors,
    element_errors,
    fmcw_chirp_errors,
    tx_weight_errors,
    uwb_errors,
)
from radarflow.catalog.storage import DEFAULT_STORE, Location
from radarflow.catalog.version import code_version
from radarflow.schemas.conventions import element_table
from radarflow.schemas.datasets import CELL_DIMS, KIND_SCHEMA, SCHEMA_VERSION, stamp_attrs
from radarflow.schemas.manifest import Manifest, ManifestError, Pose, load_manifest

# zarr's local store writes each metadata file as ``<name>.<uuid>.partial`` and renames it; a group listing that
# runs meanwhile (another task of a sweep writing the same store) sees the temporary file, skips it and warns.
# Nothing is wrong and nothing is skipped that exists, so that one message is not shown.
warnings.filterwarnings("ignore", message=r"Object at .*\.partial is not recognized as a component of a Zarr hierarchy")

CHUNK_TARGET_BYTES = 32 * 2**20
LOCK_STALE_S = 6 * 3600


class StoreError(ValueError):
    """A store-level problem (missing experiment, existing data, concurrent ingest)."""


_OPEN_CACHE: collections.OrderedDict = collections.OrderedDict()  # Store.open metadata, see there
_OPEN_LOCK = threading.Lock()


@dataclass
class Cell:
    """One capture cell to ingest: where it goes and what fills it."""

    index: tuple[int, int, int, int]  # (radar, pose, orientation, trial) positions
    key: str
    capture_index: int
    reader: Any
    part: FmcwPart | UwbPart
    sources: list[Path]


@dataclass
class IngestReport:
    experiment: str
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    data_version: str = ""
    warnings: list[str] = field(default_factory=list)  # the readers' ``*_warning`` notes, once each
    updated: list[str] = field(default_factory=list)  # experiment attrs a re-run changed (truth, description)

    @property
    def message(self) -> str:
        if not self.written and self.updated:
            return (f"{self.experiment}: all {len(self.skipped)} cell(s) already ingested; updated the "
                    f"{' and '.join(self.updated)}")
        if not self.written:
            return f"{self.experiment}: nothing to do, all {len(self.skipped)} cell(s) already ingested"
        return f"{self.experiment}: ingested {len(self.written)} cell(s), {len(self.skipped)} already present"


def resolve_store(store: str | os.PathLike | None) -> str:
    """The store root: ``store`` if given, else ``./radarflow-data`` (the CLI adds ``RADARFLOW_STORE``)."""
    return os.fspath(store) if store else DEFAULT_STORE


def cell_key(radar: str, pose: int, orientation_deg: float, trial: str) -> str:
    return f"{radar}__p{pose}__o{float(orientation_deg):g}__{trial}"


def sha256_file(path: Path, *, block: int = 8 * 2**20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(block):
            h.update(chunk)
    return h.hexdigest()


def _source_info(path: Path, base: Path, with_hash: bool) -> dict:
    st = path.stat()
    info = {"path": os.path.relpath(path, base), "size": st.st_size, "mtime": st.st_mtime}
    if with_hash:
        info["sha256"] = sha256_file(path)
    return info


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class Store:
    """A radarflow store rooted at a local path or fsspec URL.

    Examples
    --------
    >>> import tempfile
    >>> s = Store(tempfile.mkdtemp())
    >>> s.experiments()
    []
    """

    def __init__(self, root: str | os.PathLike | None = None):
        self.loc = Location.parse(resolve_store(root))

    # ------------------------------------------------------------------ catalog
    def experiments(self) -> list[str]:
        """Experiments whose template is complete (their ``layout.json`` exists)."""
        return [n for n in self.loc.listdir("ledger") if self.loc.exists("ledger", n, "layout.json")]

    def has(self, name: str) -> bool:
        return self.loc.exists("ledger", name, "layout.json")

    def require(self, name: str) -> None:
        """Raise a StoreError naming the experiments the store has unless ``name`` is one."""
        if not self.has(name):
            known = ", ".join(self.experiments()) or "none"
            raise StoreError(f"no experiment {name!r} in store {self.loc.url!r}; experiments: {known}")

    def open(self, name: str, *, dask: bool = True) -> xr.Dataset:
        """The experiment as a lazy Dataset (nothing is read but metadata).

        ``dask=True`` (default) backs every variable by dask, one task per
        zarr chunk.  ``dask=False`` gives xarray's lazily indexed zarr arrays:
        ``ds.sel(...).values`` then reads just those chunks, without a
        scheduler call per variable (~3x faster for the small per-cell reads of
        one Hydra unit, which already runs as one task of the flow's executor).

        On local stores the opened metadata is reused within the process while
        the experiment's group metadata, ``layout.json`` and ledger folder are
        unchanged (their mtimes; every ingest changes the ledger folder), which
        saves the 50-100 ms an open costs here; array data is always read from
        disk when used.
        """
        self.require(name)
        token = self._state_token(name)
        key = (self.loc.url, name, bool(dask), token)
        if token is not None:
            with _OPEN_LOCK:
                hit = _OPEN_CACHE.get(key)
                if hit is not None:
                    _OPEN_CACHE.move_to_end(key)
                    return hit.copy(deep=False)
        zs = self.loc.zarr_store("experiments", name, read_only=True)
        if dask:
            ds = xr.open_zarr(zs, consolidated=False, chunks={}, zarr_format=3)
        else:  # cache=False: a plain lazy array is never kept in memory once read
            ds = xr.open_dataset(zs, engine="zarr", consolidated=False, chunks=None, zarr_format=3, cache=False)
        if token is not None:
            with _OPEN_LOCK:
                _OPEN_CACHE[key] = ds
                while len(_OPEN_CACHE) > 8:
                    _OPEN_CACHE.popitem(last=False)
            return ds.copy(deep=False)
        return ds

    def _state_token(self, name: str) -> tuple | None:
        """mtimes that change whenever the experiment's metadata can (local stores only)."""
        if not self.loc.is_local:
            return None
        try:
            return tuple(os.stat(self.loc.path(*parts)).st_mtime_ns for parts in (
                ("experiments", name, "zarr.json"), ("ledger", name, "layout.json"), ("ledger", name, "cells")))
        except OSError:
            return None

    def missing_cells(self, name: str) -> list[str]:
        """Cells the experiment's manifest lays out that are not ingested yet (an ingest killed midway)."""
        self.require(name)
        planned = self.loc.read_json("ledger", name, "layout.json").get("cells", [])
        done = set(self.ledger(name))
        return [c for c in planned if c not in done]

    def ledger(self, name: str) -> dict[str, dict]:
        """Ledger entries of the ingested cells, by cell key."""
        out = {}
        for fn in self.loc.listdir("ledger", name, "cells"):
            if fn.endswith(".json"):
                out[fn[:-5]] = self.loc.read_json("ledger", name, "cells", fn)
        return out

    def data_version(self, name: str, cells: list[str] | None = None) -> str:
        """Hash of the source checksums of ``cells`` (default: every ingested cell)."""
        led = self.ledger(name)
        keys = sorted(led if cells is None else cells)
        missing = [k for k in keys if k not in led]
        if missing:
            raise StoreError(f"experiment {name!r} has no ledger entry for cell {missing[0]!r}; ingest it first")
        return _digest([[k, [s["sha256"] for s in led[k]["sources"]]] for k in keys])

    def show(self, name: str) -> dict:
        """A JSON-able summary: dims, variables, captured cells, truth, provenance."""
        ds = self.open(name)
        cap = np.asarray(ds["captured"].values)
        cells = []
        for r, p, o, t in zip(*np.nonzero(cap)):
            cells.append(
                {
                    "radar": str(ds.radar.values[r]),
                    "pose": int(ds.pose.values[p]),
                    "orientation_deg": float(ds.orientation.values[o]),
                    "trial": str(ds.trial.values[t]),
                }
            )
        return {
            "experiment": name,
            "schema": ds.attrs.get("schema"),
            "kind": ds.attrs.get("kind"),
            "dims": {k: int(v) for k, v in ds.sizes.items()},
            "variables": sorted(ds.data_vars),
            "captured": cells,
            "n_captured": len(cells),
            "n_cells": int(cap.size),
            "truth": json.loads(ds.attrs.get("truth", "[]")),
            "background": json.loads(ds.attrs.get("background_cells", "[]")),
            "source": json.loads(ds.attrs.get("source", "{}")),
            "data_version": self.data_version(name) if cells else "",
        }

    def delete(self, name: str) -> None:
        self.require(name)
        with self._lock(name):
            self.loc.remove("ledger", name, "layout.json")  # unlist first: a crash leaves nothing listed
            self.loc.remove("experiments", name)
            self.loc.remove("ledger", name)

    # ------------------------------------------------------------------ ingest
    def ingest(
        self,
        manifest_path: str | os.PathLike,
        *,
        overwrite: bool = False,
        progress: Callable[[str, int, int], None] | None = None,
        _fault: Callable[[str], None] | None = None,
    ) -> IngestReport:
        """Ingest every capture of a manifest (see the module docstring for the protocol).

        ``_fault`` is a test-only hook called at each protocol step (crash tests).
        """
        fault = _fault or _env_fault()
        mpath = Path(manifest_path)
        manifest = load_manifest(mpath)
        base = (mpath if mpath.is_dir() else mpath.parent).resolve()
        plan = _plan(manifest, base, mpath)
        name = manifest.experiment
        report = IngestReport(name, warnings=plan.warnings())
        with self._lock(name):
            layout = plan.layout()
            if self.has(name):
                old = self.loc.read_json("ledger", name, "layout.json")
                if overwrite:
                    self.loc.remove("ledger", name, "layout.json")
                    self.loc.remove("experiments", name)
                    self.loc.remove("ledger", name)
                elif old.get("hash") != layout["hash"]:
                    raise StoreError(
                        f"experiment {name!r} already exists in {self.loc.url!r} with a different layout "
                        f"({_layout_change(old, layout)}); re-run with --overwrite to replace it, or rename the experiment"
                    )
            elif self.loc.exists("experiments", name) or self.loc.exists("ledger", name):
                # A template that never completed: nothing in it is listed; start it again.
                self.loc.remove("experiments", name)
                self.loc.remove("ledger", name)
            if not self.has(name):
                plan.write_template(self.loc.zarr_store("experiments", name), fault)
                fault("template-written")
                self.loc.write_json(layout, "ledger", name, "layout.json")
                fault("layout-written")
            self._ingest_cells(name, plan, report, progress, fault)
            report.data_version = self.data_version(name) if report.written or report.skipped else ""
            self._stamp_source(name, mpath, plan, report)
        return report

    def _ingest_cells(self, name, plan, report, progress, fault) -> None:
        group = zarr.open_group(self.loc.zarr_store("experiments", name), mode="r+")
        captured = group["captured"]
        ledger = self.ledger(name)
        total = len(plan.cells)
        for i, cell in enumerate(plan.cells):
            done = bool(captured[cell.index])
            entry = ledger.get(cell.key)
            changed = self._changed_source(entry, cell, plan.base) if done and entry is not None else None
            if done and entry is not None and changed is None:
                report.skipped.append(cell.key)
                continue
            if done and entry is not None:
                raise StoreError(
                    f"cell {cell.key!r}: {changed} changed since it was ingested; "
                    f"re-run with --overwrite to replace the experiment"
                )
            if done:  # captured without a ledger entry cannot happen in our protocol; redo it
                captured[cell.index] = False
            # sha256 of the sources runs beside the data writes (hashlib releases the GIL)
            with ThreadPoolExecutor(max_workers=1) as hasher:
                hashed = hasher.submit(lambda c=cell: [_source_info(p, plan.base, with_hash=True) for p in c.sources])
                plan.write_cell(group, cell, fault)
                sources = hashed.result()
            fault(f"cell-data:{cell.key}")
            self.loc.write_json(
                {"cell": cell.key, "capture_index": cell.capture_index, "sources": sources, "ingested_utc": _now()},
                "ledger",
                name,
                "cells",
                f"{cell.key}.json",
            )
            fault(f"cell-ledger:{cell.key}")
            captured[cell.index] = True
            fault(f"cell-captured:{cell.key}")
            report.written.append(cell.key)
            if progress:
                progress(cell.key, i + 1, total)

    @staticmethod
    def _changed_source(entry: dict, cell: Cell, base: Path) -> str | None:
        """What differs between the cell's sources and its ledger entry (``None``: nothing).

        Size first, then the sha256 where the mtime moved (a copy or a ``touch`` changes nothing).
        """
        have = {s["path"]: s for s in entry.get("sources", [])}
        for p in cell.sources:
            info = _source_info(p, base, with_hash=False)
            old = have.get(info["path"])
            if old is None:
                return f"the source list (new file {info['path']!r})"
            if old["size"] != info["size"]:
                return f"source {info['path']!r} ({old['size']} -> {info['size']} bytes)"
            if old["mtime"] != info["mtime"] and sha256_file(p) != old["sha256"]:
                return f"the content of source {info['path']!r} (sha256)"
        if len(have) != len(cell.sources):
            return "the source list (a file was removed)"
        return None

    def _stamp_source(self, name: str, mpath: Path, plan, report: IngestReport) -> None:
        """Record provenance; a re-run that changed nothing leaves the store byte for byte as it was.

        The stamp says which code and manifest wrote the data, so a re-run that writes no cell keeps it
        even from another code version or a copy of the manifest elsewhere (an outside review saw a no-op
        re-ingest restamp ``code_version``); it is rewritten when a cell was written, the ledger differs
        (a run killed before its stamp) or the truth or description changed.
        """
        group = zarr.open_group(self.loc.zarr_store("experiments", name), mode="r+")
        led = self.ledger(name)
        n_sources = len({s["path"] for e in led.values() for s in e["sources"]})  # files (some cells share one)
        source = {
            "manifest": str(mpath.resolve()),
            "ledger": {"cells": len(led), "sources": n_sources, "data_version": report.data_version},
            "code_version": code_version(),
        }
        new = {"truth": json.dumps(plan.truth), "description": plan.description}
        old_source = json.loads(group.attrs.get("source", "{}"))
        old_source.pop("ingested_utc", None)
        changed = [k for k, v in new.items() if group.attrs.get(k) != v]
        if not report.written and old_source.get("ledger") == source["ledger"] and not changed:
            return
        if not report.written:
            report.updated = changed
        group.attrs.update({**new, "source": json.dumps({**source, "ingested_utc": _now()}, sort_keys=True)})

    @contextlib.contextmanager
    def _lock(self, name: str) -> Iterator[None]:
        """One writer per experiment on local stores (O_EXCL lock file, stale locks broken).

        Object stores have no atomic create-if-absent here: there two concurrent
        ingests of the same experiment are not guarded (documented in the README).
        """
        if not self.loc.is_local:
            yield
            return
        lockdir = Path(self.loc.path("locks"))
        lockdir.mkdir(parents=True, exist_ok=True)
        lock = lockdir / f"{name}.lock"
        for _ in range(3):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                break
            except FileExistsError:
                try:
                    stale = _lock_is_stale(lock)
                    owner = "" if stale else lock.read_text().strip()
                except FileNotFoundError:  # the holder finished between our open and our look: try again
                    continue
                if not stale:
                    raise StoreError(
                        f"experiment {name!r} is being written by another process (pid {owner or '?'}); "
                        f"wait for it to finish, then re-run"
                    ) from None
                lock.unlink(missing_ok=True)
        else:  # pragma: no cover - lost a race twice
            raise StoreError(f"could not lock experiment {name!r}; re-run")
        try:
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            yield
        finally:
            lock.unlink(missing_ok=True)

    # ------------------------------------------------------------------ export / products
    def export(self, name: str, out: str | os.PathLike) -> Path:
        """Write the experiment (data, coords, truth, attrs; no products) as a zarr folder or ``.zip``."""
        ds = self.open(name)
        out = Path(out)
        if out.exists():
            raise StoreError(f"{str(out)!r} exists; choose a new --out path or delete it first")
        tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
        ds = ds.drop_encoding()
        enc = {"iq": {"fill_value": complex(np.nan, np.nan)}}
        workdir = tmp.with_name(tmp.name + ".d") if out.suffix == ".zip" else tmp
        try:
            ds.to_zarr(workdir, mode="w", consolidated=False, zarr_format=3, encoding=enc)
            if out.suffix == ".zip":
                _zip_dir(workdir, tmp)
            os.replace(tmp, out)
        finally:
            for p in {tmp, workdir}:
                if p.is_dir():
                    shutil.rmtree(p)
                elif p.exists():
                    p.unlink()
        return out

    def write_product(self, name: str, algorithm: str, run_key: str, maps: xr.Dataset, provenance: dict) -> str:
        """Write derived maps under ``products/<algorithm>/<run_key>`` (replacing an earlier copy)."""
        self.require(name)
        ds = maps.copy()
        ds.attrs.update({k: (json.dumps(v) if isinstance(v, (dict, list)) else v) for k, v in provenance.items()})
        path = ("experiments", name, "products", algorithm, run_key)
        root = zarr.open_group(self.loc.zarr_store("experiments", name), mode="r+")
        root.require_group("products").require_group(algorithm)  # explicit groups: the hierarchy stays valid
        if not self.loc.is_local:  # object stores have no atomic rename: written in place
            ds.to_zarr(self.loc.zarr_store(*path), mode="w", consolidated=False, zarr_format=3)
            return "/".join(path[2:])
        # Local stores: written under tmp/ (outside the zarr hierarchy), then moved into place with
        # renames, so a reader or a killed writer never sees a half-written product.
        tag = f"{os.getpid()}-{time.time_ns()}"
        tmp = ("tmp", "products", f"new-{tag}")
        ds.to_zarr(self.loc.zarr_store(*tmp), mode="w", consolidated=False, zarr_format=3)
        final, staged = self.loc.path(*path), self.loc.path(*tmp)
        old = self.loc.path("tmp", "products", f"old-{tag}")
        if os.path.exists(final):
            os.replace(final, old)
        os.replace(staged, final)
        shutil.rmtree(old, ignore_errors=True)
        return "/".join(path[2:])

    def open_product(self, name: str, algorithm: str, run_key: str) -> xr.Dataset:
        path = ("experiments", name, "products", algorithm, run_key)
        if not self.loc.exists(*path, "zarr.json"):  # a product is a zarr group (the parent's zarr.json is not)
            have = sorted(k for k in self.loc.listdir(*path[:-1]) if k != "zarr.json") \
                if self.loc.exists(*path[:-1]) else []
            known = f"; its {algorithm} run keys: {', '.join(have[:8])}{' ...' if len(have) > 8 else ''}" if have else \
                "; run the algorithm first"
            raise StoreError(f"experiment {name!r} has no product {algorithm}/{run_key}{known}")
        return xr.open_zarr(self.loc.zarr_store(*path, read_only=True), consolidated=False, zarr_format=3)

    def find_product(self, name: str, algorithm: str, run_key: str) -> tuple[str, xr.Dataset] | None:
        """The product holding run ``run_key`` (its own key, or any variant's in its ``run_keys`` attr)."""
        base = ("experiments", name, "products", algorithm)
        keys = [k for k in self.loc.listdir(*base) if k != "zarr.json"] if self.loc.exists(*base) else []
        for key in sorted(keys, key=lambda k: k != run_key):  # a primary variant's key is the folder name
            try:
                prod = self.open_product(name, algorithm, key)
            except ValueError:
                continue
            if key == run_key or run_key in json.loads(prod.attrs.get("run_keys", "{}")).values():
                return key, prod
        return None


def open_experiment(name: str, store: str | os.PathLike | None = None) -> xr.Dataset:
    """Open experiment ``name`` of the store at ``store`` as a lazy Dataset."""
    return Store(store).open(name)


def _zip_dir(folder: Path, target: Path) -> None:
    """Zip a zarr folder the way zarr's ZipStore reads it (stored, paths relative to the root).

    Entries carry a fixed time stamp and mode, so exporting the same data twice gives the same bytes
    (and a re-export imports as "nothing to do", not as a changed source).
    """
    with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                info = zipfile.ZipInfo(p.relative_to(folder).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                info.file_size = p.stat().st_size  # lets zipfile pick zip64 for a chunk over 2 GiB
                with open(p, "rb") as fh, zf.open(info, "w") as out:
                    shutil.copyfileobj(fh, out, 1 << 20)


def _lock_is_stale(lock: Path) -> bool:
    try:
        pid = int(lock.read_text().strip() or "0")
    except (OSError, ValueError):
        return time.time() - lock.stat().st_mtime > 5
    if pid <= 0:
        return time.time() - lock.stat().st_mtime > 5
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return time.time() - lock.stat().st_mtime > LOCK_STALE_S


def _env_fault() -> Callable[[str], None]:
    """Test-only fault injection: ``RADARFLOW_FAULT=<step>`` kills the process at that step."""
    target = os.environ.get("RADARFLOW_FAULT")
    if not target:
        return lambda step: None

    def fault(step: str) -> None:
        if step == target or (target.endswith("*") and step.startswith(target[:-1])):
            os.kill(os.getpid(), 9)

    return fault


# ---------------------------------------------------------------------- planning
@dataclass
class _Plan:
    manifest: Manifest
    base: Path
    kind: str
    radars: list  # manifest Radar objects (from the native file for native captures)
    orientations: list[float]
    trials: list[str]
    cells: list[Cell]
    static: dict[str, np.ndarray]
    per_radar: dict[str, np.ndarray]
    n_frame: int
    frame_chunk: int
    truth: list
    background: list
    description: str = ""
    carried: dict = field(default_factory=dict)  # attrs a native import keeps from its file (capture_attrs, offsets)

    def dims(self) -> dict[str, int]:
        p0 = self.cells[0].part
        cell_dims = {
            "radar": len(self.radars),
            "pose": max(len(r.poses) for r in self.radars),
            "orientation": len(self.orientations),
            "trial": len(self.trials),
        }
        if self.kind == "fmcw":
            return cell_dims | {
                "tx_config": p0.n_tx_config,
                "frame": self.n_frame,
                "chirp": p0.n_chirp,
                "rx": p0.n_rx,
                "sample": p0.n_sample,
                "tx": self.static["tx_pos"].shape[1],
                "xy": 2,
            }
        return cell_dims | {"slow_time": self.n_frame, "range_bin": p0.n_range_bin, "xy": 2}

    def layout(self) -> dict:
        body = {
            "schema": KIND_SCHEMA[self.kind].name,
            "schema_version": SCHEMA_VERSION,
            "dims": self.dims(),
            "radars": [r.model_dump(mode="json") for r in self.radars],
            "orientations": self.orientations,
            "trials": self.trials,
            "cells": sorted(c.key for c in self.cells),
            "frame_chunk": self.frame_chunk,
            "static": {k: _digest(np.asarray(v).tolist()) for k, v in sorted({**self.static, **self.per_radar}.items())},
        }
        return {"hash": _digest(body), **body}

    # -- template --------------------------------------------------------------
    def template(self) -> xr.Dataset:
        dims = self.dims()
        schema = KIND_SCHEMA[self.kind]
        cell_shape = tuple(dims[d] for d in CELL_DIMS)
        one = (1, 1, 1, 1)
        fdim = "frame" if self.kind == "fmcw" else "slow_time"
        data_vars: dict[str, Any] = {}
        iq_dims = schema.data_vars["iq"].dims
        iq_shape = tuple(dims[d] for d in iq_dims)
        iq_chunks = tuple(1 if d in CELL_DIMS else (self.frame_chunk if d == fdim else dims[d]) for d in iq_dims)
        data_vars["iq"] = (iq_dims, da.full(iq_shape, np.nan + 1j * np.nan, dtype=np.complex64, chunks=iq_chunks))
        data_vars["captured"] = (CELL_DIMS, da.zeros(cell_shape, dtype=bool, chunks=one))
        framed = (*cell_shape, self.n_frame)
        fchunks = (*one, self.n_frame)
        data_vars["frame_valid"] = ((*CELL_DIMS, fdim), da.zeros(framed, dtype=bool, chunks=fchunks))
        if self.kind == "fmcw":
            data_vars["frame_time_s"] = ((*CELL_DIMS, fdim), da.full(framed, np.nan, dtype=np.float64, chunks=fchunks))
        else:
            data_vars["frame_counter"] = ((*CELL_DIMS, fdim), da.full(framed, -1, dtype=np.int64, chunks=fchunks))
            data_vars["range_offset_m"] = (CELL_DIMS, da.full(cell_shape, np.nan, dtype=np.float64, chunks=one))
        for k, v in {**self.static, **self.per_radar}.items():
            data_vars[k] = (_STATIC_DIMS[k], v)
        coords = {
            "radar": np.array([r.name for r in self.radars], dtype=object),
            "pose": np.arange(dims["pose"]),
            "orientation": np.asarray(self.orientations, float),
            "trial": np.array(self.trials, dtype=object),
            "xy": np.array(["x", "y"], dtype=object),
        }
        if self.kind == "fmcw":
            coords |= {d: np.arange(dims[d]) for d in ("tx_config", "frame", "chirp", "rx", "sample", "tx")}
        else:
            fps = float(self.per_radar["fps_hz"][0])
            coords |= {"slow_time": np.arange(dims["slow_time"]) / fps, "range_bin": np.arange(dims["range_bin"])}
        attrs = {
            "schema": schema.name,
            "schema_version": SCHEMA_VERSION,
            "experiment": self.manifest.experiment,
            "kind": self.kind,
            "description": self.description,
            "truth": json.dumps(self.truth),
            "background_cells": json.dumps(self.background),
            "capture_attrs": json.dumps(self.capture_attrs(), sort_keys=True, default=_jsonable),
            "source": json.dumps({"manifest": "(ingest in progress)"}),
        }
        offsets = [c.part.extra_attrs.get("rx_start_offsets_hz") for c in self.cells if getattr(c.part, "extra_attrs", None)]
        offsets = [o for o in offsets if o is not None]
        if not offsets and "rx_start_offsets_hz" in self.carried:
            offsets = [self.carried["rx_start_offsets_hz"]]
        if offsets:  # MulDar: receiving x transmitting radar start-frequency offsets (SPEC section 2)
            attrs["rx_start_offsets_hz"] = json.dumps(np.asarray(offsets[0], float).tolist())
        ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
        return stamp_attrs(ds, schema)

    def warnings(self) -> list[str]:
        """Every reader note whose key ends in ``_warning`` (e.g. MulDar's frame count), in cell order, once each."""
        notes = [v for c in self.cells for k, v in getattr(c.part, "extra_attrs", {}).items() if k.endswith("_warning")]
        return list(dict.fromkeys(str(v) for v in notes))

    def capture_attrs(self) -> dict:
        """What the readers report beyond SPEC's variables (warnings, offsets, drop counts), per cell."""
        out = dict(self.carried.get("capture_attrs", {}))  # a native import: what the first ingest's readers said
        for c in self.cells:
            extra = {**getattr(c.part, "extra_attrs", {}), **({"stats": c.part.stats} if c.part.stats else {})}
            if extra:
                out[c.key] = {**out.get(c.key, {}), **extra}
        return out

    def write_template(self, zstore, fault) -> None:
        ds = self.template()
        # zstd level 1: IQ from int16 ADCs compresses ~1.5-2x; higher levels cost speed for little gain.
        enc = {"iq": {"fill_value": complex(np.nan, np.nan), "compressors": [zarr.codecs.ZstdCodec(level=1)]}}
        for name in ("radar", "trial", "xy", "radar_model", "pose", "orientation"):
            if name in ds.variables:
                enc[name] = {"chunks": (ds[name].size,)}
        ds.to_zarr(zstore, mode="w", compute=False, consolidated=False, zarr_format=3, encoding=enc)

    # -- cells -----------------------------------------------------------------
    def write_cell(self, group: zarr.Group, cell: Cell, fault) -> None:
        part = cell.part
        idx = cell.index
        iq = group["iq"]
        n = part.n_frame if self.kind == "fmcw" else part.n_slow_time
        # Read/convert block k+1 while block k is compressed and written (both release the GIL).
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = None
            for start in range(0, n, self.frame_chunk):
                stop = min(start + self.frame_chunk, n)
                block = np.asarray(cell.reader.read(part, start, stop), np.complex64)
                where = (*idx, slice(None), slice(start, stop)) if self.kind == "fmcw" else (*idx, slice(start, stop))
                if pending is not None:
                    pending.result()
                    fault(f"cell-block:{cell.key}")
                pending = pool.submit(iq.__setitem__, where, block)
            if pending is not None:
                pending.result()
                fault(f"cell-block:{cell.key}")
        if n < self.n_frame:  # a shorter cell: clear what an earlier partial run may have left
            tail = (*idx, slice(None), slice(n, None)) if self.kind == "fmcw" else (*idx, slice(n, None))
            iq[tail] = np.complex64(np.nan + 1j * np.nan)
        valid = np.zeros(self.n_frame, bool)
        valid[:n] = np.asarray(part.frame_valid, bool)[:n]
        group["frame_valid"][idx] = valid
        if self.kind == "fmcw":
            times = np.full(self.n_frame, np.nan)
            if part.frame_time_s is not None:
                times[:n] = np.asarray(part.frame_time_s, float)[:n]
            group["frame_time_s"][idx] = times
        else:
            counter = np.full(self.n_frame, -1, np.int64)
            counter[:n] = np.asarray(part.frame_counter, np.int64)[:n]
            group["frame_counter"][idx] = counter
            group["range_offset_m"][idx] = float(part.range_offset_m)


_STATIC_DIMS = {
    "pose_xy": ("radar", "pose", "xy"),
    "pose_yaw_deg": ("radar", "pose"),
    "radar_model": ("radar",),
    "rx_pos": ("radar", "rx", "xy"),
    "tx_pos": ("radar", "tx", "xy"),
    "tx_elevated": ("radar", "tx"),
    "tx_weights": ("radar", "tx_config", "tx"),
    "tx_config_radar": ("tx_config",),
    "start_freq_hz": ("radar", "tx_config"),
    "slope_hz_per_s": ("radar",),
    "sample_rate_hz": ("radar",),
    "adc_start_s": ("radar",),
    "idle_s": ("radar",),
    "ramp_end_s": ("radar",),
    "beam_azimuth_deg": ("tx_config",),
    "bin_length_m": ("radar",),
    "carrier_hz": ("radar",),
    "fps_hz": ("radar",),
}


def _layout_change(old: dict, new: dict) -> str:
    """What differs between a stored layout (``layout.json``) and a new manifest's, in words."""

    def listed(what: str, a, b) -> str | None:
        a, b = list(a or []), list(b or [])
        if a == b:
            return None
        added, removed = [x for x in b if x not in a], [x for x in a if x not in b]
        if not added and not removed:
            return f"{what} reordered"
        shown = [f"added {added[:3]}{' ...' if len(added) > 3 else ''}" if added else "",
                 f"removed {removed[:3]}{' ...' if len(removed) > 3 else ''}" if removed else ""]
        return f"{what} {', '.join(x for x in shown if x)}"

    parts = []
    dims_a, dims_b = old.get("dims", {}), new.get("dims", {})
    dims = [f"{d} {dims_a.get(d)} -> {dims_b.get(d)}" for d in dict.fromkeys([*dims_a, *dims_b]) if dims_a.get(d) != dims_b.get(d)]
    if dims:
        parts.append("dims " + ", ".join(dims))
    ra = {r["name"]: r for r in old.get("radars", [])}
    rb = {r["name"]: r for r in new.get("radars", [])}
    parts.append(listed("radars", ra, rb))
    for n in ra.keys() & rb.keys():
        changed = [k for k in dict.fromkeys([*ra[n], *rb[n]]) if ra[n].get(k) != rb[n].get(k)]
        if changed:
            parts.append(f"radar {n!r} {'/'.join(changed)}")
    parts.append(listed("orientations", old.get("orientations"), new.get("orientations")))
    parts.append(listed("trials", old.get("trials"), new.get("trials")))
    parts.append(listed("cells", old.get("cells"), new.get("cells")))
    sa, sb = old.get("static", {}), new.get("static", {})
    static = [k for k in dict.fromkeys([*sa, *sb]) if sa.get(k) != sb.get(k)]
    if static:  # the values the files or the manifest give (chirp, element positions, poses, ...)
        parts.append("values " + ", ".join(static))
    for k in ("schema", "schema_version", "frame_chunk"):
        if old.get(k) != new.get(k) and not (k == "frame_chunk" and dims):  # the chunk follows the frame count
            parts.append(f"{k} {old.get(k)!r} -> {new.get(k)!r}")
    parts = [p for p in parts if p]
    return "; ".join(parts) if parts else "dims or cells changed"


def _fail(errors: list[str], manifest: Path | str) -> None:
    if errors:
        raise ManifestError(errors, manifest)


def _plan(m: Manifest, base: Path, mpath: Path) -> _Plan:
    """Probe every capture and lay the experiment out; raise before anything is written."""
    errors: list[str] = []
    probes: list[tuple[int, Any, list]] = []
    native = [i for i, c in enumerate(m.captures) if c.format == "native"]
    if native and len(m.captures) > 1:
        _fail([f"captures[{native[0]}]: a native capture must be the manifest's only capture"], mpath)
    for i, cap in enumerate(m.captures):
        try:
            reader = reader_for(cap.format)(cap, base, m.radars)
            _inside_base(reader.sources(), base)  # before probe: no bytes from outside the folder are used
            parts = reader.probe()
            probes.append((i, reader, parts))
        except FormatError as e:
            errors.append(f"captures[{i}] ({cap.path}): {e}")
        except OSError as e:
            errors.append(f"captures[{i}] ({cap.path}): cannot read: {e.strerror or e}")
    _fail(errors, mpath)
    radars = list(m.radars)
    truth = [t.model_dump(mode="json", exclude_none=True) for t in m.truth]
    static_override: dict[str, np.ndarray] = {}
    description, carried = m.description, {}
    if native:
        radars, truth, description, carried, static_override = _native_inputs(m, probes[0][1], mpath)
    names = [r.name for r in radars]
    orientations: dict[float, None] = {}
    trials: dict[str, None] = {}
    cells: list[Cell] = []
    coords: list[tuple[int, float, str]] = []  # (pose, orientation_deg, trial) of each cell
    background = []
    for i, reader, parts in probes:
        cap = m.captures[i]
        sources = reader.sources()  # once per capture: every part of it shares the files
        for part in parts:
            pose, orient, trial = part.cell if part.cell is not None else (cap.pose, float(cap.orientation_deg or 0.0), cap.trial)
            if part.radar not in names:
                errors.append(f"captures[{i}]: the files hold radar {part.radar!r}, which the manifest does not list")
                continue
            orientations.setdefault(float(orient), None)
            trials.setdefault(trial, None)
            cells.append(Cell((names.index(part.radar), pose, 0, 0), cell_key(part.radar, pose, orient, trial), i, reader, part, sources))
            coords.append((pose, float(orient), trial))
            if cap.background:
                background.append({"radar": part.radar, "pose": pose, "orientation_deg": float(orient), "trial": trial})
    radars = _poses_from_files(radars, cells, errors)
    _fail(errors, mpath)
    olist, tlist = sorted(orientations), list(trials)
    o_index, t_index = {o: k for k, o in enumerate(olist)}, {t: k for k, t in enumerate(tlist)}
    for c, (pose, orient, trial) in zip(cells, coords):
        c.index = (c.index[0], pose, o_index[orient], t_index[trial])
    counts = collections.Counter(c.key for c in cells)
    dup = next((k for k, n in counts.items() if n > 1), None)
    if dup:
        _fail([f"cell {dup!r} is filled by more than one capture; give each capture its own pose/orientation/trial"], mpath)
    per_radar, static = (_fmcw_constants if m.kind == "fmcw" else _uwb_constants)(m, radars, cells, errors)
    static.update(static_override)
    _fail(errors, mpath)
    _fail(_plausibility(m, radars, cells, per_radar, static) + _truth_errors(m, truth, tlist), mpath)
    n_frame = max((c.part.n_frame if m.kind == "fmcw" else c.part.n_slow_time) for c in cells)
    p0 = cells[0].part
    frame_bytes = 8 * (p0.n_tx_config * p0.n_chirp * p0.n_rx * p0.n_sample if m.kind == "fmcw" else p0.n_range_bin)
    frame_chunk = int(max(1, min(n_frame, CHUNK_TARGET_BYTES // frame_bytes)))
    keys = {c.key for c in cells}
    carried["capture_attrs"] = {k: v for k, v in carried.get("capture_attrs", {}).items() if k in keys}
    return _Plan(m, base, m.kind, radars, olist, tlist, cells, static, per_radar, n_frame, frame_chunk, truth, background,
                 description, carried)


def _native_inputs(m: Manifest, reader, mpath: Path) -> tuple[list, list, str, dict, dict]:
    """What a native file gives where the manifest does not: radars, truth, description, carried attrs, elements."""
    if reader.kind != m.kind:
        _fail([f"captures[0]: the native file is a {reader.kind!r} experiment but the manifest says kind {m.kind!r}"], mpath)
    radars = list(m.radars) or reader.radars()
    try:
        truth = [t.model_dump(mode="json", exclude_none=True) for t in m.truth] or reader.truth()
        carried = reader.carried_attrs()
    except FormatError as e:
        _fail([f"captures[0] ({m.captures[0].path}): {e}"], mpath)
    description = m.description or reader.description()  # an import without a description keeps the file's
    static = reader.static()
    if m.kind == "fmcw":  # before the per-radar arrays are sized by the models' tables
        _fail(element_count_errors(_capture_where(m, 0), radars, static["tx_pos"].shape[1], static["rx_pos"].shape[1]), mpath)
    return radars, truth, description, carried, static


def _capture_where(m: Manifest, i: int) -> str:
    """``captures[i] (path):``, with the file named for a native capture (its variables are the file's)."""
    cap = m.captures[i]
    native = f" native file {Path(cap.path).name!r}:" if cap.format == "native" else ""
    return f"captures[{i}] ({cap.path}):{native}"


def _radar_where(m: Manifest, cells: list[Cell], ri: int, name: str) -> str | None:
    """Where a radar's constants come from, for messages: its first capture (None: it has no capture)."""
    c = next((c for c in cells if c.index[0] == ri), None)
    return None if c is None else f"{_capture_where(m, c.capture_index)} radar {name!r}"


def _plausibility(m: Manifest, radars, cells: list[Cell], per_radar: dict, static: dict) -> list[str]:
    """Physical plausibility of every radar's constants (:mod:`radarflow.catalog.plausible`), one line each."""
    errors: list[str] = []
    for ri, r in enumerate(radars):
        where = _radar_where(m, cells, ri, r.name)
        if where is None:
            continue
        if m.kind == "fmcw":
            errors += fmcw_chirp_errors(where, r.model, {k: v[ri] for k, v in per_radar.items()}, cells[0].part.n_sample)
            errors += element_errors(where, r.model, static["rx_pos"][ri], static["tx_pos"][ri])
        else:
            errors += uwb_errors(where, {k: v[ri] for k, v in per_radar.items()})
    if m.kind == "fmcw":
        captured = [any(c.index[0] == ri for c in cells) for ri in range(len(radars))]
        errors += tx_weight_errors(_capture_where(m, cells[0].capture_index), per_radar["tx_weights"],
                                   static["tx_config_radar"], [r.name for r in radars], captured)
    return errors


def _truth_errors(m: Manifest, truth: list, trials: list[str]) -> list[str]:
    """Truth entries naming a trial the experiment lacks (the manifest's own check cannot see a native file's trials)."""
    if not any(c.format == "native" for c in m.captures):
        return []  # the manifest's check_semantics has compared them with the captures' trials
    cap = m.captures[0]
    shown = ", ".join(repr(t) for t in trials[:8]) + (" ..." if len(trials) > 8 else "")
    errors = []
    for i, t in enumerate(truth):
        if t["trial"] in trials:
            continue
        if m.truth:
            errors.append(f"truth[{i}].trial: {t['trial']!r} is not a trial of native file {cap.path!r} (its trials: {shown})")
        else:
            errors.append(f"{_capture_where(m, 0)} attr 'truth' entry [{i}] names "
                          f"trial {t['trial']!r}, which the file does not hold (its trials: {shown}); fix the name or drop the entry")
    return errors


def _inside_base(sources: list[Path], base: Path) -> None:
    """Every file a capture reads must resolve inside the manifest folder (options and symlinks included)."""
    root = os.path.realpath(base)
    for p in sources:
        real = os.path.realpath(p)
        if real != root and not real.startswith(root + os.sep):
            raise FormatError(
                f"source {os.path.relpath(p, base)!r} resolves to {real!r}, outside the manifest folder (an option path or a symlink "
                f"escapes it); copy the file into the folder"
            )


def _consistent(errors: list[str], what: str, values: list, names: list[str], same: str = "chirp") -> Any:
    """The first capture's value, with an error for a capture that differs.

    Equal within 1e-6 relative: some formats store these as float32 (an X4 baseband-iq header's
    bin length 0.0514 reads 0.05139999836683273), others as decimal text or float64.
    """
    first = values[0]
    for v, n in zip(values[1:], names[1:]):
        if np.shape(v) != np.shape(first) or not np.allclose(np.asarray(v), np.asarray(first), rtol=1e-6, atol=0):
            errors.append(f"{n}: {what} {np.asarray(v).tolist()!r} differs from {names[0]}'s {np.asarray(first).tolist()!r}; "
                          f"every capture of one radar must use the same {same}")
            break
    return first


def _fmcw_constants(m: Manifest, radars, cells: list[Cell], errors: list[str]):
    """Per-radar chirp constants, element tables and TX weights, checked across captures."""
    p0 = cells[0].part
    for c in cells[1:]:
        for attr in ("n_rx", "n_sample", "n_chirp", "n_tx_config"):
            if getattr(c.part, attr) != getattr(p0, attr):
                errors.append(
                    f"captures[{c.capture_index}]: {attr[2:]} count {getattr(c.part, attr)} differs from "
                    f"captures[{cells[0].capture_index}]'s {getattr(p0, attr)}; every radar of one experiment "
                    f"needs the same numbers of rx, samples, chirps and tx configurations"
                )
                return {}, {}
    nr, n_txc = len(radars), p0.n_tx_config
    tables = []
    for r in radars:
        mirror = any(
            bool(m.captures[c.capture_index].options.get("mirror_azimuth", False)) for c in cells if c.part.radar == r.name
        )
        tables.append(element_table(r.model, mirror_azimuth=mirror))
    n_tx = max(t.n_tx for t in tables)
    n_pose = max(len(r.poses) for r in radars)
    out = {
        "start_freq_hz": np.zeros((nr, n_txc)),
        "slope_hz_per_s": np.zeros(nr),
        "sample_rate_hz": np.zeros(nr),
        "adc_start_s": np.zeros(nr),
        "idle_s": np.zeros(nr),
        "ramp_end_s": np.zeros(nr),
        "tx_weights": np.zeros((nr, n_txc, n_tx), np.complex64),
    }
    tx_config_radar = None
    beams = None
    for ri, r in enumerate(radars):
        mine = [c for c in cells if c.part.radar == r.name]
        if not mine:
            continue
        where = [f"captures[{c.capture_index}]" for c in mine]
        for k in ("slope_hz_per_s", "sample_rate_hz", "adc_start_s", "idle_s", "ramp_end_s"):
            out[k][ri] = _consistent(errors, k, [getattr(c.part, k) for c in mine], where)
        out["start_freq_hz"][ri] = _consistent(errors, "start_freq_hz", [np.broadcast_to(c.part.start_freq_hz, (n_txc,)) for c in mine], where)
        w = _consistent(errors, "tx_weights", [np.asarray(c.part.tx_weights) for c in mine], where)
        out["tx_weights"][ri, :, : np.shape(w)[1]] = w
        tcr = [np.asarray(c.part.tx_config_radar, int) for c in mine]
        tx_config_radar = _consistent(errors, "tx_config_radar", ([tx_config_radar] if tx_config_radar is not None else []) + tcr, ["first capture"] + where)
        ba = [c.part.beam_azimuth_deg for c in mine if c.part.beam_azimuth_deg is not None]
        if ba:
            beams = _consistent(errors, "beam_azimuth_deg", ([beams] if beams is not None else []) + ba, ["first capture"] + where)
    static = {
        "pose_xy": np.zeros((nr, n_pose, 2)),
        "pose_yaw_deg": np.zeros((nr, n_pose)),
        "radar_model": np.array([r.model for r in radars], dtype=object),
        "rx_pos": _stack_rx([_rx_rows(t, r, cells, errors) for t, r in zip(tables, radars)], radars, errors),
        "tx_pos": np.stack([np.pad(t.tx_pos, ((0, n_tx - t.n_tx), (0, 0))) for t in tables]),
        "tx_elevated": np.stack([np.pad(t.tx_elevated, (0, n_tx - t.n_tx)) for t in tables]),
        "tx_config_radar": np.asarray(tx_config_radar, np.int64),
    }
    if beams is not None:
        static["beam_azimuth_deg"] = np.asarray(beams, float)
    _poses(radars, static)
    return out, static


def _stack_rx(rows: list[np.ndarray], radars, errors: list[str]) -> np.ndarray:
    """(radar, rx, 3); the experiment's ``rx`` dimension is shared, so every radar must hold as many RX."""
    counts = {r.name: len(x) for r, x in zip(radars, rows)}
    if len(set(counts.values())) > 1:
        errors.append(f"radars hold different numbers of RX channels {counts}; enable as many RX on each "
                      "(rxChannelEn), or ingest them as separate experiments")
        n = min(counts.values())
        rows = [x[:n] for x in rows]
    return np.stack(rows)


def _rx_rows(table, radar, cells: list[Cell], errors: list[str]) -> np.ndarray:
    """The element-table RX rows a radar's captures hold, in stream order (``extra_attrs['rx_channels']``, else all)."""
    chans = [(c, c.part.extra_attrs.get("rx_channels")) for c in cells if c.part.radar == radar.name]
    chans = [(c, list(x)) for c, x in chans if x is not None]
    if not chans:
        return table.rx_pos
    (c0, first), *rest = chans
    for c, x in rest:
        if x != first:
            errors.append(
                f"captures[{c.capture_index}]: rx channels {x} differ from captures[{c0.capture_index}]'s {first}; "
                "every capture of one radar must enable the same RX"
            )
            break
    return table.rx_pos[first]


def _uwb_constants(m: Manifest, radars, cells: list[Cell], errors: list[str]):
    p0 = cells[0].part
    for c in cells[1:]:
        if c.part.n_range_bin != p0.n_range_bin:
            errors.append(
                f"captures[{c.capture_index}]: {c.part.n_range_bin} range bins differ from "
                f"captures[{cells[0].capture_index}]'s {p0.n_range_bin}; one experiment needs one range-bin count"
            )
            return {}, {}
    nr, n_pose = len(radars), max(len(r.poses) for r in radars)
    out = {"bin_length_m": np.zeros(nr), "carrier_hz": np.zeros(nr), "fps_hz": np.zeros(nr)}
    for ri, r in enumerate(radars):
        mine = [c for c in cells if c.part.radar == r.name]
        where = [f"captures[{c.capture_index}]" for c in mine]
        for k in out:
            out[k][ri] = _consistent(errors, k, [getattr(c.part, k) for c in mine], where,
                                     same="range axis and frame rate") if mine else np.nan
    fps = [f for f in out["fps_hz"] if np.isfinite(f)]
    if fps and not np.allclose(fps, fps[0]):
        errors.append(f"radars run at different frame rates {fps!r}; one experiment needs one fps (the slow_time grid)")
    out["fps_hz"][~np.isfinite(out["fps_hz"])] = fps[0] if fps else np.nan
    static = {
        "pose_xy": np.zeros((nr, n_pose, 2)),
        "pose_yaw_deg": np.zeros((nr, n_pose)),
        "radar_model": np.array([r.model for r in radars], dtype=object),
    }
    _poses(radars, static)
    return out, static


def _poses_from_files(radars, cells: list[Cell], errors: list[str]) -> list:
    """The manifest's radars, a radar without poses given those its MulDar ``configs.yml`` files hold.

    SPEC section 2: "where a format's own files hold poses (MulDar configs.yml), the manifest's poses
    win when given".  Pose index ``k`` of such a radar is the configs pose of its captures with
    ``pose: k``; indices must run 0..n-1 and one index must not get two different poses.
    """
    out = []
    for i, r in enumerate(radars):
        if r.poses:
            out.append(r)
            continue
        got: dict[int, tuple] = {}
        for c in cells:
            if c.part.radar != r.name:
                continue
            pose = getattr(c.part, "pose", None)
            if pose is None:
                errors.append(f"captures[{c.capture_index}]: configs.yml gives no pose for radar {r.name!r}; "
                              f"give radars[{i}].poses in the manifest")
                continue
            xyz = (float(pose["x"]), float(pose["y"]), float(pose["yaw_deg"]))
            k = c.index[1]
            if got.setdefault(k, xyz) != xyz:
                errors.append(f"captures[{c.capture_index}]: radar {r.name!r} pose {k} is {list(xyz)} in this recording's "
                              f"configs.yml but {list(got[k])} in another's; give each pose its own index, or radars[{i}].poses")
        if got and sorted(got) != list(range(len(got))):
            errors.append(f"radars[{i}].poses: none given and the captures use pose indices {sorted(got)}; "
                          f"number them 0..{len(got) - 1}, or give the poses")
        out.append(r.model_copy(update={"poses": [Pose(x=x, y=y, yaw_deg=yaw) for (x, y, yaw) in
                                                  (got[k] for k in sorted(got))]}))
    return out


def _poses(radars, static: dict) -> None:
    for ri, r in enumerate(radars):
        for pi, p in enumerate(r.poses):
            static["pose_xy"][ri, pi] = (p.x, p.y)
            static["pose_yaw_deg"][ri, pi] = p.yaw_deg
