"""SPEC section 3: the FMCW and UWB experiment datasets as data, with ``validate`` and builders.

A :class:`DatasetSchema` lists every dim, variable (dims, dtype kind, units,
long_name) and required attr.  :func:`validate` collects every violation into
one :class:`SchemaError`.  :func:`build_fmcw` / :func:`build_uwb` make small
valid synthetic datasets for tests and the demo.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from radarflow.schemas.conventions import element_table

SCHEMA_VERSION = 1
CELL_DIMS = ("radar", "pose", "orientation", "trial")


class SchemaError(ValueError):
    """One or more schema violations; ``errors`` lists every one."""

    def __init__(self, errors: list[str], what: str = "dataset"):
        self.errors = list(errors)
        head = f"{what}: {len(self.errors)} schema violation(s): "
        super().__init__(head + "; ".join(self.errors))


@dataclass(frozen=True)
class Var:
    dims: tuple[str, ...]
    kind: str  # numpy dtype kind(s) accepted: "c" complex, "f" float, "b" bool, "i" int, "U"/"O" str
    units: str
    long_name: str
    dtype: str | None = None  # exact dtype where SPEC fixes it


@dataclass(frozen=True)
class DatasetSchema:
    name: str
    dims: tuple[str, ...]
    coords: dict[str, Var]
    data_vars: dict[str, Var]
    required_attrs: tuple[str, ...] = ("schema", "schema_version", "experiment", "kind", "truth", "source")
    optional_vars: tuple[str, ...] = field(default_factory=tuple)

    @property
    def all_vars(self) -> dict[str, Var]:
        return {**self.coords, **self.data_vars}


_COMMON_COORDS = {
    "radar": Var(("radar",), "UOT", "1", "radar name"),
    "pose": Var(("pose",), "i", "1", "pose index"),
    "orientation": Var(("orientation",), "f", "degree", "rotation about the reference point, added to yaw"),
    "trial": Var(("trial",), "UOT", "1", "trial name"),
    "xy": Var(("xy",), "UOT", "1", "planar component"),
}
_COMMON_VARS = {
    "captured": Var(CELL_DIMS, "b", "1", "capture cell holds ingested data"),
    "pose_xy": Var(("radar", "pose", "xy"), "f", "m", "radar reference point, global frame"),
    "pose_yaw_deg": Var(("radar", "pose"), "f", "degree", "boresight heading, CCW from global +x"),
    "radar_model": Var(("radar",), "UOT", "1", "radar model"),
}

FMCW = DatasetSchema(
    name="radarflow.fmcw",
    dims=("radar", "pose", "orientation", "trial", "tx_config", "frame", "chirp", "rx", "sample", "tx", "xy"),
    coords={
        **_COMMON_COORDS,
        "tx_config": Var(("tx_config",), "i", "1", "transmit configuration (TDM slot, beam or MulDar slot)"),
        "frame": Var(("frame",), "i", "1", "frame index"),
        "chirp": Var(("chirp",), "i", "1", "chirp loop index within a frame"),
        "rx": Var(("rx",), "i", "1", "receive element index"),
        "sample": Var(("sample",), "i", "1", "ADC sample index"),
        "tx": Var(("tx",), "i", "1", "transmit element index"),
    },
    data_vars={
        "iq": Var(
            (*CELL_DIMS, "tx_config", "frame", "chirp", "rx", "sample"),
            "c",
            "1",
            "complex baseband IF samples, SPEC section 1 sign convention",
            "complex64",
        ),
        **_COMMON_VARS,
        "frame_valid": Var((*CELL_DIMS, "frame"), "b", "1", "frame holds data"),
        "frame_time_s": Var((*CELL_DIMS, "frame"), "f", "s", "frame timestamp from the capture files"),
        "rx_pos": Var(("radar", "rx", "xy"), "f", "m", "receive element position, radar-local frame"),
        "tx_pos": Var(("radar", "tx", "xy"), "f", "m", "transmit element position, radar-local frame"),
        "tx_elevated": Var(("radar", "tx"), "b", "1", "transmit element off the azimuth plane"),
        "tx_weights": Var(("radar", "tx_config", "tx"), "c", "1", "complex TX weights per configuration", "complex64"),
        "tx_config_radar": Var(("tx_config",), "i", "1", "index of the transmitting radar"),
        "start_freq_hz": Var(("radar", "tx_config"), "f", "Hz", "chirp start frequency"),
        "slope_hz_per_s": Var(("radar",), "f", "Hz s-1", "chirp slope"),
        "sample_rate_hz": Var(("radar",), "f", "Hz", "complex ADC sample rate"),
        "adc_start_s": Var(("radar",), "f", "s", "ADC start time after ramp start"),
        "idle_s": Var(("radar",), "f", "s", "idle time between chirps"),
        "ramp_end_s": Var(("radar",), "f", "s", "ramp end time"),
    },
    optional_vars=("beam_azimuth_deg",),
)
FMCW_OPTIONAL = {
    "beam_azimuth_deg": Var(("tx_config",), "f", "degree", "TX beam steering azimuth, radar-local"),
}

UWB = DatasetSchema(
    name="radarflow.uwb",
    dims=("radar", "pose", "orientation", "trial", "slow_time", "range_bin", "xy"),
    coords={
        **_COMMON_COORDS,
        "slow_time": Var(("slow_time",), "f", "s", "slow time on the frame-counter grid (k / fps)"),
        "range_bin": Var(("range_bin",), "i", "1", "range bin index"),
    },
    data_vars={
        "iq": Var(
            (*CELL_DIMS, "slow_time", "range_bin"),
            "c",
            "1",
            "complex baseband range bins (X4 down-conversion); NaN where dropped",
            "complex64",
        ),
        **_COMMON_VARS,
        "frame_valid": Var((*CELL_DIMS, "slow_time"), "b", "1", "frame received"),
        "frame_counter": Var((*CELL_DIMS, "slow_time"), "i", "1", "radar frame counter, -1 where dropped"),
        "range_offset_m": Var(CELL_DIMS, "f", "m", "range of bin 0"),
        "bin_length_m": Var(("radar",), "f", "m", "range bin length"),
        "carrier_hz": Var(("radar",), "f", "Hz", "carrier frequency"),
        "fps_hz": Var(("radar",), "f", "Hz", "frame rate"),
    },
)

SCHEMAS = {FMCW.name: FMCW, UWB.name: UWB}
KIND_SCHEMA = {"fmcw": FMCW, "uwb": UWB}


def schema_for(ds: xr.Dataset) -> DatasetSchema:
    name = ds.attrs.get("schema")
    if name not in SCHEMAS:
        raise SchemaError([f"attr 'schema' is {name!r}; expected one of {sorted(SCHEMAS)}"])
    return SCHEMAS[name]


def _check_var(name: str, da: xr.DataArray, spec: Var) -> list[str]:
    errs = []
    if tuple(da.dims) != spec.dims:
        errs.append(f"variable {name!r} has dims {tuple(da.dims)}; expected {spec.dims}")
    kind = da.dtype.kind
    if kind not in spec.kind:
        errs.append(f"variable {name!r} has dtype {da.dtype}; expected kind {spec.kind!r}")
    elif spec.dtype and str(da.dtype) != spec.dtype:
        errs.append(f"variable {name!r} has dtype {da.dtype}; expected {spec.dtype}")
    for attr, want in (("units", spec.units), ("long_name", None)):
        got = da.attrs.get(attr)
        if got is None:
            errs.append(f"variable {name!r} lacks attr {attr!r}")
        elif want is not None and got != want:
            errs.append(f"variable {name!r} has units {got!r}; expected {want!r}")
    return errs


def validate(ds: xr.Dataset, schema: DatasetSchema | None = None, *, check_values: bool = True) -> None:
    """Check ``ds`` against ``schema`` (default: the one its ``schema`` attr names).

    Collects every violation and raises one :class:`SchemaError`.  With
    ``check_values`` the small variables are also checked for finite values
    (NaN/inf in ``iq`` is only allowed where ``frame_valid`` is false; checking
    ``iq`` reads it, so pass ``check_values=False`` for lazy big datasets).

    Examples
    --------
    >>> validate(build_fmcw())
    >>> ds = build_fmcw().drop_vars("captured")
    >>> try:
    ...     validate(ds)
    ... except SchemaError as e:
    ...     print(e.errors)
    ["missing variable 'captured'"]
    """
    errors: list[str] = []
    if schema is None:
        try:
            schema = schema_for(ds)
        except SchemaError as e:
            raise e from None
    for attr in schema.required_attrs:
        if attr not in ds.attrs:
            errors.append(f"missing attr {attr!r}")
    if ds.attrs.get("schema", schema.name) != schema.name:
        errors.append(f"attr 'schema' is {ds.attrs.get('schema')!r}; expected {schema.name!r}")
    if "truth" in ds.attrs:
        try:
            json.loads(ds.attrs["truth"])
        except (TypeError, ValueError):
            errors.append("attr 'truth' is not a JSON string")
    extra_dims = set(ds.dims) - set(schema.dims)
    if extra_dims:
        errors.append(f"unexpected dims {sorted(extra_dims)}; allowed {list(schema.dims)}")
    specs = schema.all_vars
    optional = FMCW_OPTIONAL if schema is FMCW else {}
    for name, spec in specs.items():
        if name not in ds.variables:
            errors.append(f"missing variable {name!r}")
            continue
        errors += _check_var(name, ds[name], spec)
    for name, spec in optional.items():
        if name in ds.variables:
            errors += _check_var(name, ds[name], spec)
    for dim, size in ds.sizes.items():
        if size == 0:
            errors.append(f"dim {dim!r} has length 0")
    if "radar" in ds.coords and len(set(ds["radar"].values.tolist())) != ds.sizes.get("radar", 0):
        errors.append("coordinate 'radar' has duplicate names")
    if "trial" in ds.coords and len(set(ds["trial"].values.tolist())) != ds.sizes.get("trial", 0):
        errors.append("coordinate 'trial' has duplicate names")
    if check_values and not errors:
        errors += _check_values(ds, schema)
    if errors:
        raise SchemaError(errors, what=f"experiment {ds.attrs.get('experiment', '?')!r}")


def _check_values(ds: xr.Dataset, schema: DatasetSchema) -> list[str]:
    errs = []
    small = [n for n, v in schema.data_vars.items() if n != "iq" and v.kind == "f"]
    for name in small:
        vals = np.asarray(ds[name].values)
        bad = ~np.isfinite(vals)
        if name == "frame_time_s":
            continue  # NaN where the files hold no timestamp
        if bad.any():
            errs.append(f"variable {name!r} holds {int(bad.sum())} non-finite value(s)")
    iq = np.asarray(ds["iq"].values)
    valid = np.asarray(ds["frame_valid"].values) & np.asarray(ds["captured"].values)[(...,) + (None,)]
    frame_axis = 5 if schema is FMCW else 4
    shape = [1] * iq.ndim
    shape[: frame_axis + 1] = valid.shape[:4] + (1,) * (frame_axis - 4) + valid.shape[4:]
    valid_b = np.broadcast_to(valid.reshape(shape), iq.shape)
    nonfinite = ~np.isfinite(iq) & valid_b
    if nonfinite.any():
        errs.append(f"variable 'iq' holds {int(nonfinite.sum())} non-finite sample(s) in valid frames")
    return errs


def _attrs_of(spec: Var) -> dict[str, str]:
    return {"units": spec.units, "long_name": spec.long_name}


def stamp_attrs(ds: xr.Dataset, schema: DatasetSchema) -> xr.Dataset:
    """Give every variable of ``schema`` its ``units`` and ``long_name``."""
    specs = {**schema.all_vars, **(FMCW_OPTIONAL if schema is FMCW else {})}
    for name, spec in specs.items():
        if name in ds.variables:
            ds[name].attrs.update(_attrs_of(spec))
    return ds


def _experiment_attrs(kind: str, experiment: str, schema: DatasetSchema, truth: list | None) -> dict:
    return {
        "schema": schema.name,
        "schema_version": SCHEMA_VERSION,
        "experiment": experiment,
        "kind": kind,
        "truth": json.dumps(truth or []),
        "source": json.dumps({"builder": "radarflow.schemas.datasets"}),
    }


def build_fmcw(
    *,
    experiment: str = "synthetic-fmcw",
    radars: tuple[str, ...] = ("r0",),
    model: str = "ti-awr2243boost",
    n_pose: int = 1,
    orientations: tuple[float, ...] = (0.0,),
    trials: tuple[str, ...] = ("t000",),
    n_tx_config: int = 2,
    n_frame: int = 4,
    n_chirp: int = 2,
    n_sample: int = 16,
    seed: int = 0,
) -> xr.Dataset:
    """A small valid FMCW dataset with random ``iq`` (for tests and the demo).

    Examples
    --------
    >>> ds = build_fmcw(n_frame=3)
    >>> ds.iq.dims[:5], ds.sizes["frame"]
    (('radar', 'pose', 'orientation', 'trial', 'tx_config'), 3)
    """
    rng = np.random.default_rng(seed)
    table = element_table(model)
    nr, n_rx, n_tx = len(radars), table.n_rx, table.n_tx
    cell = (nr, n_pose, len(orientations), len(trials))
    shape = (*cell, n_tx_config, n_frame, n_chirp, n_rx, n_sample)
    iq = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(np.complex64)
    weights = np.zeros((nr, n_tx_config, n_tx), np.complex64)
    for c in range(n_tx_config):
        weights[c % nr, c, (c // nr) % n_tx] = 1.0
    ds = xr.Dataset(
        {
            "iq": (FMCW.data_vars["iq"].dims, iq),
            "captured": (CELL_DIMS, np.ones(cell, bool)),
            "frame_valid": ((*CELL_DIMS, "frame"), np.ones((*cell, n_frame), bool)),
            "frame_time_s": ((*CELL_DIMS, "frame"), np.broadcast_to(np.arange(n_frame) * 0.1, (*cell, n_frame)).copy()),
            "pose_xy": (("radar", "pose", "xy"), np.stack([np.arange(nr * n_pose, dtype=float).reshape(nr, n_pose) * 0.5, np.zeros((nr, n_pose))], -1)),
            "pose_yaw_deg": (("radar", "pose"), np.full((nr, n_pose), 90.0)),
            "radar_model": (("radar",), np.array([model] * nr, dtype=object)),
            "rx_pos": (("radar", "rx", "xy"), np.broadcast_to(table.rx_pos, (nr, n_rx, 2)).copy()),
            "tx_pos": (("radar", "tx", "xy"), np.broadcast_to(table.tx_pos, (nr, n_tx, 2)).copy()),
            "tx_elevated": (("radar", "tx"), np.broadcast_to(table.tx_elevated, (nr, n_tx)).copy()),
            "tx_weights": (("radar", "tx_config", "tx"), weights),
            "tx_config_radar": (("tx_config",), np.arange(n_tx_config) % nr),
            "start_freq_hz": (("radar", "tx_config"), np.full((nr, n_tx_config), 77e9)),
            "slope_hz_per_s": (("radar",), np.full(nr, 60e12)),
            "sample_rate_hz": (("radar",), np.full(nr, 10e6)),
            "adc_start_s": (("radar",), np.full(nr, 6e-6)),
            "idle_s": (("radar",), np.full(nr, 10e-6)),
            "ramp_end_s": (("radar",), np.full(nr, 40e-6)),
        },
        coords=_cell_coords(radars, n_pose, orientations, trials)
        | {
            "tx_config": np.arange(n_tx_config),
            "frame": np.arange(n_frame),
            "chirp": np.arange(n_chirp),
            "rx": np.arange(n_rx),
            "sample": np.arange(n_sample),
            "tx": np.arange(n_tx),
        },
        attrs=_experiment_attrs("fmcw", experiment, FMCW, None),
    )
    return stamp_attrs(ds, FMCW)


def _cell_coords(radars, n_pose, orientations, trials) -> dict:
    return {
        "radar": np.array(radars, dtype=object),
        "pose": np.arange(n_pose),
        "orientation": np.asarray(orientations, float),
        "trial": np.array(trials, dtype=object),
        "xy": np.array(["x", "y"], dtype=object),
    }


def build_uwb(
    *,
    experiment: str = "synthetic-uwb",
    radars: tuple[str, ...] = ("uwb",),
    n_pose: int = 1,
    orientations: tuple[float, ...] = (0.0,),
    trials: tuple[str, ...] = ("t000",),
    n_slow_time: int = 32,
    n_range_bin: int = 24,
    fps_hz: float = 17.0,
    seed: int = 0,
) -> xr.Dataset:
    """A small valid UWB dataset with random ``iq``.

    Examples
    --------
    >>> build_uwb(n_slow_time=8).iq.shape
    (1, 1, 1, 1, 8, 24)
    """
    rng = np.random.default_rng(seed)
    nr = len(radars)
    cell = (nr, n_pose, len(orientations), len(trials))
    shape = (*cell, n_slow_time, n_range_bin)
    iq = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(np.complex64)
    ds = xr.Dataset(
        {
            "iq": (UWB.data_vars["iq"].dims, iq),
            "captured": (CELL_DIMS, np.ones(cell, bool)),
            "frame_valid": ((*CELL_DIMS, "slow_time"), np.ones((*cell, n_slow_time), bool)),
            "frame_counter": ((*CELL_DIMS, "slow_time"), np.broadcast_to(np.arange(n_slow_time, dtype=np.int64), (*cell, n_slow_time)).copy()),
            "range_offset_m": (CELL_DIMS, np.full(cell, 0.18)),
            "bin_length_m": (("radar",), np.full(nr, 0.0514)),
            "carrier_hz": (("radar",), np.full(nr, 7.29e9)),
            "fps_hz": (("radar",), np.full(nr, fps_hz)),
            "pose_xy": (("radar", "pose", "xy"), np.stack([np.arange(n_pose, dtype=float)[None].repeat(nr, 0), np.zeros((nr, n_pose))], -1)),
            "pose_yaw_deg": (("radar", "pose"), np.full((nr, n_pose), 90.0)),
            "radar_model": (("radar",), np.array(["xethru-x4m03"] * nr, dtype=object)),
        },
        coords=_cell_coords(radars, n_pose, orientations, trials)
        | {"slow_time": np.arange(n_slow_time) / fps_hz, "range_bin": np.arange(n_range_bin)},
        attrs=_experiment_attrs("uwb", experiment, UWB, None),
    )
    return stamp_attrs(ds, UWB)
