"""PNG pictures: quick-looks of captures, algorithm maps with truth, error CDFs.

Reads from the catalog and results tables, calls ops for the transforms, and
writes PNG files (matplotlib, Agg backend).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib import patheffects  # noqa: E402

from radarflow.catalog import results as rs  # noqa: E402
from radarflow.catalog.store import Store  # noqa: E402
from radarflow.ops import quicklook as ql  # noqa: E402
from radarflow.ops.metrics import outline_points  # noqa: E402
from radarflow.schemas.results import METRICS  # noqa: E402


def _pick(ds: xr.Dataset, radar, pose, orientation, trial) -> dict:
    """The first captured cell matching the given selectors."""
    cap = ds["captured"]
    sel = {k: v for k, v in (("radar", radar), ("pose", pose), ("orientation", orientation), ("trial", trial)) if v is not None}
    for k, v in sel.items():
        if v not in ds[k].values.tolist():
            raise ValueError(f"{k} {v!r} is not in the experiment; valid: {ds[k].values.tolist()}")
    sub = cap.sel(sel) if sel else cap
    hits = np.argwhere(np.atleast_1d(sub.values).reshape(tuple(sub.sizes[d] for d in sub.dims) or (1,)))
    if len(hits) == 0:
        raise ValueError(f"no captured cell matches {sel or 'the experiment'}; see `radarflow catalog show`")
    first = dict(zip(sub.dims, hits[0]))
    return {**sel, **{d: _scalar(sub[d].values[i]) for d, i in first.items()}}


def _scalar(v):
    return v.item() if hasattr(v, "item") else v


def plot_capture(store: Store, experiment: str, out: Path, *, radar=None, pose=None, orientation=None, trial=None) -> list[Path]:
    """Quick-look PNGs of one capture cell."""
    ds = store.open(experiment)
    cell = _pick(ds, radar, pose, orientation, trial)
    c = ds.sel(cell)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{experiment}_{cell['radar']}_p{cell['pose']}_o{cell['orientation']:g}_{cell['trial']}"
    if ds.attrs["kind"] == "fmcw":
        return _fmcw_quicklook(c, out, stem)
    return _uwb_quicklook(c, out, stem)


def _fmcw_quicklook(c: xr.Dataset, out: Path, stem: str) -> list[Path]:
    valid = np.flatnonzero(c.frame_valid.values)
    if len(valid) == 0:
        raise ValueError("this capture has no valid frame to plot")
    frame = c.iq.isel(frame=int(valid[0])).values  # (tx_config, chirp, rx, sample)
    fs, slope = float(c.sample_rate_hz), float(c.slope_hz_per_s)
    n = frame.shape[-1]
    rng = ql.range_axis_m(n, fs, slope)
    rp = ql.range_fft(frame)  # (tx_config, chirp, rx, range)
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.5))
    ax[0].plot(rng, ql.db((np.abs(rp) ** 2).mean(axis=(0, 1, 2))))
    ax[0].set(xlabel="range (m)", ylabel="power (dB)", title="range profile (mean over tx, chirps, rx)")
    rd = ql.range_doppler(frame[0])
    ax[1].imshow(ql.db(rd), aspect="auto", origin="lower", extent=[rng[0], rng[-1], -0.5, 0.5], cmap="viridis")
    ax[1].set(xlabel="range (m)", ylabel="Doppler (cycles/chirp)", title="range-Doppler (tx_config 0)")
    lam = ql.wavelength_m(float(c.start_freq_hz.values[0]), slope, float(c.adc_start_s), n, fs)
    az = np.linspace(-90, 90, 181)
    ra = ql.range_azimuth(rp.mean(axis=1), c.tx_weights.values, c.tx_pos.values[:, 1], c.rx_pos.values[:, 1], lam, az)
    ax[2].imshow(ql.db(ra), aspect="auto", origin="lower", extent=[rng[0], rng[-1], az[0], az[-1]], cmap="viridis")
    ax[2].set(xlabel="range (m)", ylabel="azimuth (deg, + left)", title="range-azimuth (delay-and-sum, all tx_configs)")
    return [_save(fig, out / f"{stem}_quicklook.png", stem)]


def _save(fig, path: Path, title: str | None = None, dpi: int = 110) -> Path:
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _uwb_quicklook(c: xr.Dataset, out: Path, stem: str) -> list[Path]:
    from radarflow.ops.breathing import sigma_profile

    iq = c.iq.load()
    rng = float(c.range_offset_m) + np.arange(c.sizes["range_bin"]) * float(c.bin_length_m)
    fps = float(c.fps_hz)
    sig = sigma_profile(iq, valid=c.frame_valid, fps_hz=fps, bandpass=True).values
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.5))
    mag = np.abs(iq.values)
    ax[0].imshow(mag.T, aspect="auto", origin="lower", extent=[0, iq.sizes["slow_time"] / fps, rng[0], rng[-1]], cmap="magma")
    ax[0].set(xlabel="slow time (s)", ylabel="range (m)", title="|baseband| (dropped frames blank)")
    ax[1].plot(rng, sig)
    ax[1].set(xlabel="range (m)", ylabel="std over slow time", title="breathing-band (0.1-0.8 Hz) variance profile")
    return [_save(fig, out / f"{stem}_quicklook.png", stem)]


def _products_for(store: Store, experiment: str, algorithm: str, trial: str | None) -> list[tuple[str, xr.Dataset]]:
    base = ("experiments", experiment, "products", algorithm)
    found, others = [], set()
    for key in store.loc.listdir(*base):
        try:
            p = store.open_product(experiment, algorithm, key)
        except ValueError:
            continue
        unit = json.loads(p.attrs.get("unit", "{}"))
        if trial is None or unit.get("trial") == trial:
            found.append((key, p))
        else:
            others.add(str(unit.get("trial")))
    if not found and others:
        raise ValueError(f"no {algorithm} products for trial {trial!r} of experiment {experiment!r}; trials with "
                         f"products: {', '.join(sorted(others))}")
    if not found:
        raise ValueError(f"no {algorithm} products for experiment {experiment!r}" + (f" trial {trial!r}" if trial else "")
                         + f"; run `radarflow run {algorithm} --experiment {experiment}` first")
    return found


# truth markers with a black edge, visible both on the maps' dark colours and on the light grey of the cells
# a stage did not evaluate (NaN); a filled X in the field of view, a star beyond it
_TRUTH_STYLE = {"target": "w", "reflector": "c", "clutter": "0.6"}
_NOT_EVALUATED = "0.9"


def _draw_truth_and_radars(ax, ds: xr.Dataset, trial: str | None) -> None:
    for t in json.loads(ds.attrs.get("truth", "[]")):
        if trial is not None and t["trial"] != trial:
            continue
        for o in t["objects"]:
            pts = outline_points(o)
            role = o.get("role", "target")
            colour = _TRUTH_STYLE[role]
            if len(pts) == 1:
                beyond = bool(o.get("beyond_fov"))
                ax.plot(*pts[0], marker="*" if beyond else "X", mfc=colour, mec="k", mew=1.0, ms=13 if beyond else 11,
                        ls="none", label=f"{role} (beyond FoV)" if beyond else role)
            else:
                ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=2, label=role,
                        path_effects=[patheffects.withStroke(linewidth=3.5, foreground="k")])
    xy = ds.pose_xy.values.reshape(-1, 2)
    ax.plot(xy[:, 0], xy[:, 1], "r^", mec="k", ms=9, ls="none", label="radar")


def _legend(ax) -> None:
    """One entry per label (truth roles, radar, detections), in the order first drawn."""
    handles, labels = ax.get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    if seen:
        ax.legend(list(seen.values()), list(seen), loc="best", fontsize=7, framealpha=0.85)


def plot_product(store: Store, algorithm: str, experiment: str, out: Path, *, trial: str | None = None,
                 run_key: str | None = None) -> list[Path]:
    """Every 2-D map of the algorithm's products in the global frame, with truth and radar positions.

    ``run_key`` picks one run: the product's own key or the run key of any of its variants (the
    ``run_key`` column of the results tables).
    """
    ds = store.open(experiment)
    products = _products_for(store, experiment, algorithm, trial)
    if run_key is not None:
        found = store.find_product(experiment, algorithm, run_key)
        if found is None:
            raise ValueError(f"no {algorithm} product of experiment {experiment!r} has run key {run_key!r}; its run keys: "
                             + ", ".join(k for k, _ in products))
        products = [found]
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for key, prod in products:
        unit = json.loads(prod.attrs.get("unit", "{}"))
        maps = _map_order(algorithm, [str(v) for v in prod.data_vars if prod[v].ndim == 2 and prod[v].dtype != bool])
        if not maps:
            continue
        fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 5), squeeze=False)
        dets = _detections_of(store, json.loads(prod.attrs.get("run_keys", "{}")))
        for ax, name in zip(axes[0], maps):
            mesh = _draw_map(ax, prod[name], ds, unit)
            fig.colorbar(mesh, ax=ax, shrink=0.8, label=_colour_label(prod[name]))
            _draw_truth_and_radars(ax, ds, unit.get("trial"))
            _draw_detections(ax, algorithm, name, dets)
            ax.set(title=name, xlabel="x (m)", ylabel="y (m)", aspect="equal")
            ax.set_facecolor(_NOT_EVALUATED)
        _legend(axes[0][0])
        fig.suptitle(f"{algorithm} {experiment} {unit.get('trial', '')} {unit.get('radar') or ''} run {key}"
                     + _changed_params(algorithm, prod.attrs.get("params")))
        fig.tight_layout()
        path = out / f"{experiment}_{algorithm}_{unit.get('trial', key)}_{key}.png"
        fig.savefig(path, dpi=100, bbox_inches="tight")  # the colour bars' labels stay inside the image
        plt.close(fig)
        paths.append(path)
    return paths


PREFERRED = {
    "hydra": ["tcr_single_bounce", "tcr_double_bounce", "tcr_triple_bounce"],
    "muldar": ["mono", "multi", "muldar"],
    "mpl": ["sigma-superposition", "mpl"],
}


def _changed_params(algorithm: str, params_attr: str | dict | None) -> str:
    """The run's parameters that differ from the defaults, for the title (``""`` when none or unknown)."""
    from radarflow.flows.runs import resolve_params

    try:
        params = json.loads(params_attr) if isinstance(params_attr, str) else dict(params_attr or {})
        defaults = resolve_params(algorithm, {}).model_dump(mode="json")
    except (TypeError, ValueError):
        return ""
    changed = [f"{k}={json.dumps(v)}" for k, v in sorted(params.items()) if k in defaults and defaults[k] != v]
    if len(changed) > 6:
        changed = changed[:6] + [f"and {len(changed) - 6} more"]
    return "\n" + ", ".join(changed) if changed else ""


def _map_order(algorithm: str, names: list[str]) -> list[str]:
    """The paper figures' panels first (Hydra TCR per order, MULDAR's Mono/Multi/MULDAR triptych)."""
    pref = [n for n in PREFERRED.get(algorithm, []) if n in names]
    return pref or sorted(names)


def _coord_along(da: xr.DataArray, dim: str, hint: str) -> np.ndarray:
    """The physical coordinate along ``dim`` (e.g. ``range_m`` on dim ``range``), else the index."""
    for name, c in da.coords.items():
        if c.dims == (dim,) and hint in str(name):
            return np.asarray(c.values, float)
    return np.asarray(da[dim].values, float)


def _detections_of(store: Store, run_keys: dict[str, str]) -> list[tuple]:
    if not run_keys:
        return []
    keys = ", ".join(f"'{k}'" for k in run_keys.values() if rs.RUN_KEY_RE.match(k))
    con = rs.connect(store.loc)
    return con.execute(f"SELECT variant, \"order\", x_m, y_m FROM detections WHERE run_key IN ({keys})").fetchall()


def _draw_detections(ax, algorithm: str, panel: str, dets: list[tuple]) -> None:
    """Hydra: the detections of order <= the panel's; point-cloud methods: only when few."""
    order = {"single": 1, "double": 2, "triple": 3}
    if algorithm == "hydra":
        k = next((v for n, v in order.items() if n in panel), 3)
        pts = [(x, y) for var, o, x, y in dets if var != "baseline" and (o or 0) <= k]
    else:
        pts = [(x, y) for var, o, x, y in dets if var == panel]
        if len(pts) > 50:
            return
    if pts:
        xy = np.asarray(pts)
        ax.plot(xy[:, 0], xy[:, 1], "o", mfc="none", mec="lime", ms=11, mew=1.5, ls="none", label="detections",
                path_effects=[patheffects.withStroke(linewidth=3, foreground="k")])


def _draw_map(ax, da: xr.DataArray, ds: xr.Dataset, unit: dict):
    vals = np.asarray(da.values, float)
    rdim = next((d for d in da.dims if "range" in d), None)
    adim = next((d for d in da.dims if "azimuth" in d or "angle" in d), None)
    if rdim and adim:
        da = da.transpose(rdim, adim)
        r = _coord_along(da, rdim, "range")
        a = np.deg2rad(_coord_along(da, adim, "azimuth"))
        ri = ds.radar.values.tolist().index(unit["radar"]) if unit.get("radar") in ds.radar.values.tolist() else 0
        pi = unit.get("pose") or 0
        px, py = ds.pose_xy.values[ri, pi]
        yaw = np.deg2rad(float(ds.pose_yaw_deg.values[ri, pi]) + float(unit.get("orientation_deg") or 0.0))
        # explicit polar cell edges (midpoints, extended by half a step at both ends): the cell
        # centres mapped to x, y are not monotonic, so pcolormesh cannot infer the edges itself
        R, A = np.meshgrid(_edges(r), _edges(a), indexing="ij")
        return ax.pcolormesh(px + R * np.cos(yaw + A), py + R * np.sin(yaw + A), np.asarray(da.values, float),
                             shading="flat", cmap="inferno", norm=_norm(vals))
    ydim, xdim = da.dims
    x, y = np.asarray(da[xdim].values, float), np.asarray(da[ydim].values, float)
    return ax.imshow(vals, origin="lower", extent=[x[0], x[-1], y[0], y[-1]], cmap="inferno", aspect="auto",
                     norm=_norm(vals))


def _colour_label(da: xr.DataArray) -> str:
    """The colour bar's label: the map's ``units`` (the panel title names the map) and the stretch."""
    units = str(da.attrs.get("units") or "1")
    return ("linear" if units == "1" else units) + ", gamma-0.4 colours"


def _edges(c: np.ndarray) -> np.ndarray:
    """Cell edges of 1-D cell centres ``c`` (n + 1 values; a single centre gets a unit-width cell)."""
    c = np.asarray(c, float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[1:] + c[:-1]) / 2
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _norm(vals: np.ndarray):
    """A gamma stretch so that weak multi-bounce peaks stay visible next to the strongest one."""
    from matplotlib.colors import PowerNorm

    finite = vals[np.isfinite(vals)]
    hi = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    return PowerNorm(gamma=0.4, vmin=0.0, vmax=hi)


CDF_ORDER = {
    "hydra": ["baseline", "single-bounce", "double-bounce", "triple-bounce"],
    "muldar": ["mono", "multi", "muldar"],
}


def _spec_order(metric: str) -> tuple[int, str]:
    """SPEC section 4's metrics in its order, then any others alphabetically."""
    return (METRICS.index(metric), "") if metric in METRICS else (len(METRICS), metric)


def _cdf_order(algorithm: str, variants: set[str]) -> list[str]:
    """The papers' order of the variants (baseline first, then increasing order), any others after, sorted."""
    pref = [v for v in CDF_ORDER.get(algorithm, []) if v in variants]
    return pref + sorted(variants - set(pref))


HEADLINE_METRIC = {"hydra": "localization_error", "mpl": "chamfer", "muldar": "chamfer_sq"}


def plot_cdf(store: Store, algorithm: str, out: Path, *, metric: str | None = None, experiment: str | None = None,
             sweep_id: str | None = None, code_version: str | None = None, all_runs: bool = False,
             note: Callable[[str], None] | None = None) -> Path:
    """Empirical CDF of a metric per variant (Hydra Fig. 13d, TTW Fig. 3).

    ``experiment``, ``sweep_id`` and ``code_version`` select rows; a name that no row has (a misspelt
    sweep id, an unknown metric) raises ``ValueError`` listing the known ones.  With ``sweep_id``, only the
    runs of the sweep's latest complete run are drawn unless ``all_runs``
    (:func:`radarflow.catalog.results.current_runs_clause`).
    """
    if algorithm not in HEADLINE_METRIC:
        raise ValueError(rs.unknown_value("unknown algorithm", algorithm, HEADLINE_METRIC, label="valid"))
    metric = metric or HEADLINE_METRIC[algorithm]
    con = rs.connect(store.loc)
    metrics = sorted(set(METRICS) | set(rs.distinct(con, "metrics", "metric")), key=_spec_order)
    if metric not in metrics:
        raise ValueError(rs.unknown_value("unknown metric", metric, metrics, label="valid"))
    rs.require_known(con, "metrics", experiment=experiment, sweep_id=sweep_id)
    where, args, chosen = " AND algorithm = ? AND metric = ? AND isfinite(value)", [algorithm, metric], []
    for col, val in (("experiment", experiment), ("sweep_id", sweep_id), ("code_version", code_version)):
        if val:
            where += f" AND {col} = ?"
            args.append(val)
            chosen.append(f"{col} {val!r}")
    current, current_args = rs.current_runs(con, store.loc, sweep_id, all_runs, where, args, note=note)
    sql = "SELECT variant, value, unit FROM metrics WHERE true" + where
    rows = con.execute(sql + current, args + current_args).fetchall()
    if not rows:
        picked = f" with {', '.join(chosen)}" if chosen else ""
        raise ValueError(f"no finite {metric!r} values for {algorithm}{picked}; run it first (radarflow run {algorithm} ...)")
    units = sorted({r[2] for r in rows if r[2]})
    unit = f" {units[0]}" if len(units) == 1 else ""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for i, variant in enumerate(_cdf_order(algorithm, {r[0] for r in rows})):
        v = np.sort([r[1] for r in rows if r[0] == variant])
        # the empirical CDF from 0 at the smallest value; earlier curves drawn wider, so that a later one lying on
        # top of an earlier (e.g. Hydra's baseline and single bounce without side-lobe detections) leaves it visible
        ax.step(np.r_[v[0], v], np.r_[0.0, np.arange(1, len(v) + 1) / len(v)], where="post", lw=max(1.3, 3.4 - 0.7 * i),
                label=f"{variant} (n={len(v)}, median {np.median(v):.2f}{unit})")
    ax.set(xlabel=f"{metric} ({unit.strip()})" if unit else metric, ylabel="CDF", title=f"{algorithm}: {metric}",
           ylim=(0, 1.02))
    ax.grid(alpha=0.3)
    ax.legend()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"cdf_{algorithm}_{metric}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
