"""``format: native``: an experiment exported by ``radarflow export`` (zarr directory or .zip).

The file carries exactly SPEC section 3's names; a file built by other tools
with those names imports too.  Every captured cell becomes one part, with
``part.cell = (pose, orientation_deg, trial)``.  Radars, poses, element
positions and truth come from the file; a manifest's ``radars``, ``truth`` and
``description`` win when given (its truth is checked against the file's trials
at plan time).  ``capture_attrs`` and ``rx_start_offsets_hz`` of an earlier
ingest are kept.

A zip may hold the group at its root (as ``radarflow export`` writes it) or in the one folder it
holds (``zip -r pt.zip pt.zarr``, or one level more).  Physical plausibility of the values (units
slipped behind correct unit strings) is checked for every format at plan time:
:mod:`radarflow.catalog.plausible`.

Two names may be left out of a file built by other tools, because SPEC makes
them depend on what the source holds: ``frame_time_s`` (SPEC: "where the
files hold timestamps"; without it the store holds NaN, as for a raw format
without timestamps) and the ``source`` attr (provenance, which ingest writes
afresh from the manifest and ledger in any case).
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import ClassVar

import numpy as np
import xarray as xr
import zarr
from pydantic import ValidationError

from radarflow.catalog.formats import register
from radarflow.catalog.formats.base import FmcwPart, FormatError, UwbPart
from radarflow.schemas.conventions import FMCW_MODELS, UWB_MODELS
from radarflow.schemas.datasets import FMCW, UWB, SchemaError, validate
from radarflow.schemas.manifest import Pose, Radar, Truth, validation_messages

MAX_FRAMES = 10_000_000
"""Frames (or slow-time samples) per cell a native file may claim: 163 h of XeThru X4 at 17 fps."""
MAX_LOADED_VALUES = 2**27
"""Elements of any variable but ``iq`` (those are read whole: coordinates, ``frame_valid``, ``frame_time_s``)."""


def _check_claimed_shapes(group: zarr.Group, path: Path) -> None:
    """Refuse metadata that claims more than radarflow would read, before anything is allocated.

    xarray loads every dimension coordinate on open, and the reader loads the per-frame variables
    whole; a corrupt ``zarr.json`` claiming 10**12 frames otherwise asks for terabytes.
    """
    for name, arr in group.arrays():
        dims = list(getattr(arr.metadata, "dimension_names", None) or [])
        for dim in ("frame", "slow_time"):
            if dim in dims and arr.shape[dims.index(dim)] > MAX_FRAMES:
                raise FormatError(
                    f"native file {path.name!r}: {name!r} claims {arr.shape[dims.index(dim)]:,} {dim} entries, more "
                    f"than the {MAX_FRAMES:,} per cell radarflow imports; the metadata is corrupt, or split the capture"
                )
        if name == "iq" and any(d in dims for d in ("frame", "slow_time")):
            _check_iq_backed(arr, dims, path)
        if name != "iq" and math.prod(arr.shape) > MAX_LOADED_VALUES:
            raise FormatError(
                f"native file {path.name!r}: {name!r} claims shape {tuple(arr.shape)} ({math.prod(arr.shape):,} values, "
                f"more than the {MAX_LOADED_VALUES:,} radarflow reads whole); the metadata is corrupt, or split the "
                f"experiment"
            )


def _check_iq_backed(arr: zarr.Array, dims: list[str], path: Path) -> None:
    """Refuse an ``iq`` whose stored chunks cannot hold even half the frames it claims.

    zarr reads a chunk that is not stored as its fill value, so a ``zarr.json`` whose frame count
    was raised (or a copy that lost its chunk files) would be read, checked and written frame block
    by frame block: hours of work and a store of fill values.  Each stored chunk backs at most its
    own extent along the frame axis, so ``stored chunks x frames per chunk`` bounds the frames that
    hold data whatever the other axes.  The bound is loose on purpose: cells that were not captured,
    and chunks that zarr left out because they held only the fill value (a run of dropped frames),
    still import.
    """
    dim = "frame" if "frame" in dims else "slow_time"
    axis = dims.index(dim)
    claimed, per_chunk = int(arr.shape[axis]), int(arr.chunks[axis])
    if claimed == 0:
        return
    stored = int(arr.nchunks_initialized)
    if 2 * stored * per_chunk < claimed:
        raise FormatError(
            f"native file {path.name!r}: 'iq' claims {claimed:,} {dim} entries but its stored chunks ({stored:,}, "
            f"{per_chunk:,} entries each along {dim}) hold at most {stored * per_chunk:,}; the file is truncated or its "
            f"zarr.json was edited (re-export it with 'radarflow export')"
        )


_ZIP_CLUTTER = ("__MACOSX", ".DS_Store")
"""Top-level zip entries that archivers add beside the content (macOS Finder's resource forks)."""
MAX_ZIP_DEPTH = 2
"""Folders a zip may wrap the group in: ``zip -r pt.zip pt.zarr`` gives one, ``zip -r pt.zip export/pt.zarr`` two."""


def zip_group_path(path: Path) -> str:
    """Where in a zip the experiment group sits: ``""`` (the root, as ``radarflow export`` writes it) or the one
    folder the zip holds (``zip -r pt.zip pt.zarr``), at most :data:`MAX_ZIP_DEPTH` levels down."""
    with zipfile.ZipFile(path) as zf:
        names = [n for n in zf.namelist() if n.split("/", 1)[0] not in _ZIP_CLUTTER]
    prefix = ""
    for _ in range(MAX_ZIP_DEPTH + 1):
        if f"{prefix}zarr.json" in names:
            return prefix.rstrip("/")
        below = [n[len(prefix):] for n in names if n.startswith(prefix)]
        tops = {n.split("/", 1)[0] for n in below if n}
        folders = {n.split("/", 1)[0] for n in below if "/" in n}
        if len(tops) != 1 or tops != folders:
            break
        prefix += f"{tops.pop()}/"
    where = f"its folder {prefix.rstrip('/')!r}" if prefix else "its root"
    folder = prefix.rstrip("/").rsplit("/", 1)[-1] or f"{path.stem}.zarr"
    raise FormatError(
        f"native file {path.name!r}: no zarr group (zarr.json) at {where}; zip the folder's contents, not the folder "
        f"(cd {folder} && zip -r ../{path.name} .), or write the zip with 'radarflow export'"
    )


def open_native(path: Path) -> xr.Dataset:
    """Open an exported experiment lazily; raise :class:`FormatError` naming the file.

    A zip may hold the group at its root (``radarflow export``) or inside the one folder it holds
    (``zip -r pt.zip pt.zarr``): :func:`zip_group_path`.
    """
    if not path.exists():
        raise FormatError(f"native file {str(path)!r} does not exist; give the exported .zarr folder or .zip")
    try:
        group = zip_group_path(path) if path.suffix == ".zip" else ""
        store = zarr.storage.ZipStore(path, mode="r") if path.suffix == ".zip" else path
        _check_claimed_shapes(zarr.open_group(store, path=group, mode="r", zarr_format=3), path)
        return xr.open_zarr(store, group=group or None, consolidated=False, chunks={}, zarr_format=3)
    except FormatError:
        raise
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, zarr.errors.BaseZarrError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise FormatError(f"native file {path.name!r} is not a zarr v3 experiment ({msg}); export it with 'radarflow export'") from None


@register
class NativeReader:
    format: ClassVar[str] = "native"

    def __init__(self, capture, base_dir: Path, radars=None):
        self.path = Path(base_dir) / capture.path
        self.ds = open_native(self.path)
        self.kind = self.ds.attrs.get("kind")
        self.ds.attrs.setdefault("source", "{}")  # ingest writes its own provenance (module docstring)
        if self.kind == "fmcw" and "frame_time_s" not in self.ds.variables and "frame_valid" in self.ds.variables:
            var = FMCW.data_vars["frame_time_s"]  # no timestamps in the file: NaN, as the raw formats without them
            self.ds["frame_time_s"] = xr.full_like(self.ds["frame_valid"], np.nan, dtype=np.float64).assign_attrs(
                units=var.units, long_name=var.long_name)

    def sources(self) -> list[Path]:
        if self.path.is_dir():
            return sorted(p for p in self.path.rglob("*") if p.is_file())
        return [self.path]

    def schema(self):
        return FMCW if self.kind == "fmcw" else UWB

    def radars(self) -> list[Radar]:
        ds = self.ds
        out = []
        for i, name in enumerate(ds["radar"].values.tolist()):
            xy = np.asarray(ds["pose_xy"].values[i], float)
            yaw = np.asarray(ds["pose_yaw_deg"].values[i], float)
            poses = [Pose(x=float(a), y=float(b), yaw_deg=float(c)) for (a, b), c in zip(xy, yaw)]
            out.append(Radar(name=str(name), model=str(ds["radar_model"].values[i]), poses=poses))
        return out

    def truth(self) -> list:
        """The file's truth, each entry checked as a manifest's ``truth:`` entry is (its trials: at plan time)."""
        try:
            truth = json.loads(self.ds.attrs.get("truth", "[]"))
        except ValueError:
            raise FormatError(f"native file {self.path.name!r}: attr 'truth' is not JSON; fix or remove it") from None
        if not isinstance(truth, list):
            raise FormatError(f"native file {self.path.name!r}: attr 'truth' is a JSON {type(truth).__name__}; "
                              f"expected a list of {{trial, objects}} entries (SPEC section 2)")
        out = []
        for i, entry in enumerate(truth):
            try:
                out.append(Truth.model_validate(entry).model_dump(mode="json", exclude_none=True))
            except ValidationError as e:
                raise FormatError(f"native file {self.path.name!r}: attr 'truth' entry [{i}]: {validation_messages(e)[0]}") from None
        return out

    def description(self) -> str:
        return str(self.ds.attrs.get("description", ""))

    def carried_attrs(self) -> dict:
        """Attrs of an earlier ingest that a re-import keeps: ``capture_attrs`` (per cell, what the raw
        readers reported) and MulDar's ``rx_start_offsets_hz`` (the offsets the files did not hold)."""
        out: dict = {}
        for key in ("capture_attrs", "rx_start_offsets_hz"):
            if key in self.ds.attrs:
                try:
                    out[key] = json.loads(self.ds.attrs[key]) if isinstance(self.ds.attrs[key], str) else self.ds.attrs[key]
                except ValueError:
                    raise FormatError(f"native file {self.path.name!r}: attr {key!r} is not JSON; fix or remove it") from None
        if not isinstance(out.get("capture_attrs", {}), dict):
            raise FormatError(f"native file {self.path.name!r}: attr 'capture_attrs' is not a JSON object keyed by cell")
        return out

    def probe(self) -> list:
        ds = self.ds
        if self.kind not in ("fmcw", "uwb"):
            raise FormatError(f"native file {self.path.name!r}: attr 'kind' is {self.kind!r}; expected 'fmcw' or 'uwb'")
        try:
            validate(ds, self.schema(), check_values=False)
        except SchemaError as e:
            raise FormatError(f"native file {self.path.name!r}: {e}") from None
        self._check_small_values()
        self._check_models()
        captured = np.asarray(ds["captured"].values)
        parts = []
        for r, p, o, t in zip(*np.nonzero(captured)):
            parts.append(self._part(int(r), int(p), int(o), int(t)))
        if not parts:
            raise FormatError(f"native file {self.path.name!r} holds no captured cell; nothing to import")
        self._check_iq_finite(parts)
        return parts

    def _check_small_values(self) -> None:
        for name, var in self.schema().data_vars.items():
            if name == "iq" or var.kind not in ("f", "c") or name == "frame_time_s":
                continue
            vals = np.asarray(self.ds[name].values)
            if not np.isfinite(vals).all():
                raise FormatError(f"native file {self.path.name!r}: variable {name!r} holds NaN/inf; fix the file")

    def _check_models(self) -> None:
        models = FMCW_MODELS if self.kind == "fmcw" else UWB_MODELS
        for name, model in zip(self.ds["radar"].values.tolist(), self.ds["radar_model"].values.tolist()):
            if model not in models:
                raise FormatError(f"native file {self.path.name!r}: variable 'radar_model' of radar {name!r} is "
                                  f"{model!r}; valid {self.kind} models: {', '.join(models)}")

    def _check_iq_finite(self, parts) -> None:
        # A full pass over the data before anything is written: a bad file writes nothing.
        for part in parts:
            r, p, o, t = part._index
            for start in range(0, self._n_frames(), 256):
                block = self.read(part, start, min(start + 256, self._n_frames()))
                valid = part.frame_valid[start : start + block.shape[1 if self.kind == "fmcw" else 0]]
                blk = block[:, valid] if self.kind == "fmcw" else block[valid]
                if not np.isfinite(blk).all():
                    raise FormatError(
                        f"native file {self.path.name!r}: iq holds NaN/inf in valid frames of cell "
                        f"(radar={part.radar!r}, pose={p}, orientation={self.ds['orientation'].values[o]}, "
                        f"trial={part.cell[2]!r}); mark those frames invalid or fix the data"
                    )

    def _n_frames(self) -> int:
        return self.ds.sizes["frame" if self.kind == "fmcw" else "slow_time"]

    def _part(self, r: int, p: int, o: int, t: int):
        ds = self.ds
        sel = dict(radar=r, pose=p, orientation=o, trial=t)
        name = str(ds["radar"].values[r])
        cell = (p, float(ds["orientation"].values[o]), str(ds["trial"].values[t]))
        valid = np.asarray(ds["frame_valid"][sel].values, bool)
        if self.kind == "fmcw":
            times = np.asarray(ds["frame_time_s"][sel].values, float)
            part = FmcwPart(
                radar=name,
                n_frame=ds.sizes["frame"],
                n_tx_config=ds.sizes["tx_config"],
                n_chirp=ds.sizes["chirp"],
                n_rx=ds.sizes["rx"],
                n_sample=ds.sizes["sample"],
                start_freq_hz=np.asarray(ds["start_freq_hz"].values[r], float),
                slope_hz_per_s=float(ds["slope_hz_per_s"].values[r]),
                sample_rate_hz=float(ds["sample_rate_hz"].values[r]),
                adc_start_s=float(ds["adc_start_s"].values[r]),
                idle_s=float(ds["idle_s"].values[r]),
                ramp_end_s=float(ds["ramp_end_s"].values[r]),
                tx_weights=np.asarray(ds["tx_weights"].values[r]),
                tx_config_radar=np.asarray(ds["tx_config_radar"].values, int),
                frame_valid=valid,
                frame_time_s=times,
                beam_azimuth_deg=(np.asarray(ds["beam_azimuth_deg"].values, float) if "beam_azimuth_deg" in ds else None),
                cell=cell,
            )
        else:
            part = UwbPart(
                radar=name,
                n_slow_time=ds.sizes["slow_time"],
                n_range_bin=ds.sizes["range_bin"],
                fps_hz=float(ds["fps_hz"].values[r]),
                range_offset_m=float(ds["range_offset_m"][sel].values),
                bin_length_m=float(ds["bin_length_m"].values[r]),
                carrier_hz=float(ds["carrier_hz"].values[r]),
                frame_counter=np.asarray(ds["frame_counter"][sel].values, np.int64),
                frame_valid=valid,
                cell=cell,
            )
        part._index = (r, p, o, t)
        return part

    def static(self) -> dict[str, np.ndarray]:
        """Element positions as the file has them (radar-local, m)."""
        if self.kind != "fmcw":
            return {}
        return {k: np.asarray(self.ds[k].values) for k in ("rx_pos", "tx_pos", "tx_elevated")}

    def read(self, part, start: int, stop: int) -> np.ndarray:
        r, p, o, t = part._index
        iq = self.ds["iq"].data
        if self.kind == "fmcw":
            return np.asarray(iq[r, p, o, t, :, start:stop], np.complex64)
        return np.asarray(iq[r, p, o, t, start:stop, :], np.complex64)
