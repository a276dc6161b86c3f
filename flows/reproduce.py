"""``radarflow reproduce hydra|mpl|muldar [--quick]``: the papers' headline comparisons on simulated scenes.

Each plan is a sweep (scenarios simulated into the store, cached by parameters)
run on Prefect + Dask like any other; the analysis then reads the Parquet
metrics back with DuckDB, computes the papers' statistics with bootstrap
intervals and prints them next to the papers' numbers.  The table is also
written to ``<store>/results/reproduce/<algorithm>[-quick].json``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
import yaml

from radarflow.catalog import results as rs
from radarflow.catalog.store import Store
from radarflow.ops.stats import bootstrap_ci, p90, ratio_ci
from radarflow.schemas.conventions import global_to_local

HELDOUT_RNG_SEED = 2026  # drawn once, 2026-12-21, before any run on these scenes; never changed since


def heldout_scenes(folder: Path, n_scenes: int = 6, n_trials: int = 8) -> list[Path]:
    """Write the held-out Hydra scene files (docs/scenes.md format) into ``folder``; their paths.

    Open rooms the paper's figures do not show and no default was chosen on:
    scene ``k`` has ``1 + k // 2`` reflectors (metal cylinder, trashcan or
    chair, 1.5-3.2 m) inside the transmit sector, a single beam at 0 deg for
    even ``k`` (reflectors within +-3 deg) and a -20..20 deg sweep for odd
    ``k`` (within +-18 deg), and ``n_trials`` trials of one human at 1.5-4 m
    and 40-85 deg to either side, outside every beam's main lobe.  The draw
    is fixed by :data:`HELDOUT_RNG_SEED`, so every run simulates the same
    scenes (the simulation seed varies the noise and surface roughness).
    """
    rng = np.random.default_rng(HELDOUT_RNG_SEED)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n_scenes):
        beams: list[float] | str = [0] if k % 2 == 0 else "-20:20:10"
        span = 3 if k % 2 == 0 else 18
        objects = []
        for i in range(1 + k // 2):
            kind = ["cylinder", "trashcan", "chair"][rng.integers(3)]
            objects.append({"id": f"r{i}", "kind": kind, "range_m": float(np.round(rng.uniform(1.5, 3.2), 2)),
                            "azimuth_deg": float(np.round(rng.uniform(-span, span), 1)), "role": "reflector"})
        trials = {}
        for t in range(n_trials):
            side = rng.choice([-1, 1])
            az = float(np.round(side * rng.uniform(40, 85), 1))
            trials[f"t{t}"] = [{"id": "h", "kind": "human", "range_m": float(np.round(rng.uniform(1.5, 4.0), 2)),
                                "azimuth_deg": az}]
        doc = {"experiment": f"hydra-heldout-{k}", "description": "held-out open room (flows/reproduce.py)",
               "beams_deg": beams, "objects": objects, "trials": trials}
        path = folder / f"heldout{k}.yaml"
        text = yaml.safe_dump(doc, sort_keys=False)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        paths.append(path)
    return paths


def _plan(alg: str, quick: bool, workdir: Path = Path(".cache")) -> dict:
    if alg == "hydra":
        grid = {"grid_step_m": "1.0"} if quick else {}
        seeds = [0] if quick else [0, 1]
        exps = [{"scenario": f"hydra-fig12-setup{k}", "seeds": seeds, "set": grid} for k in (1, 2, 3)]
        # held-out open rooms: the same pipeline on scenes no default was chosen on
        exps += [{"scenario": "hydra-scene", "seeds": seeds, "set": {"scene": str(p)}}
                 for p in heldout_scenes(workdir / "heldout-scenes")]
        exps += [{"scenario": "hydra-fig9", "seeds": seeds}, {"scenario": "hydra-fig11", "seeds": seeds}]
        # Fig. 16(a): double-bounce RSS over range, per reflector material (Fig. 14(a) setup)
        exps += [{"scenario": "hydra-fig14", "seeds": [0], "set": {"setup": "a", "reflector": k}}
                 for k in ("trashcan", "human", "chair")]
        # Fig. 17(b)-(c): more reflectors, wider beam sweeps
        pos = {"positions": "6"} if quick else {}
        counts = ("1", "2", "4") if quick else ("1", "2", "3", "4")
        sweeps = ("10", "40") if quick else ("10", "20", "40", "60")
        exps += [{"scenario": "hydra-fig17", "seeds": [0], "set": {"layout": "count", "reflectors": n, **pos}}
                 for n in counts]
        exps += [{"scenario": "hydra-fig17", "seeds": [0], "set": {"layout": "sweep", "sweep_deg": h, **pos}}
                 for h in sweeps]
        return {"algorithm": "hydra", "experiments": exps}
    if alg == "mpl":
        seeds = list(range(3 if quick else 20))
        exps = []
        for env in ("los", "wall"):
            for pos in ("3", "5"):
                for rot in ("false", "true"):
                    for seed in seeds:
                        people = str(3 + seed % 3)
                        sets = {"positions": pos, "rotation": rot, "people": people, "duration_s": "20" if quick else "30"}
                        # through the wall: the known wall (front face 1.2 m, 25 cm, assumed eps_r 3.0;
                        # ops/mpl.py wall compensation, not in the paper) -- the scene's own values
                        known = {"wall_distance_m": 1.2, "wall_thickness_m": 0.25} if env == "wall" else {}
                        exps.append({"scenario": f"ttw-{env}", "seeds": [seed], "set": sets, "params": known})
        return {"algorithm": "mpl", "experiments": exps}
    if alg == "muldar":
        angles = "-40,-20,0,20,40" if quick else "-45:45:5"
        exps = [{"scenario": "muldar-planar", "seeds": [0], "set": {"material": m, "angles": angles}}
                for m in ("metal", "plastic", "wood", "fabric", "drywall")]
        exps.append({"scenario": "muldar-ghost", "seeds": [0]})
        if not quick:
            exps += [{"scenario": "muldar-curve", "seeds": [0]}, {"scenario": "muldar-objects", "seeds": [0]}]
        return {"algorithm": "muldar", "experiments": exps}
    raise ValueError(f"unknown algorithm {alg!r}; valid: hydra, mpl, muldar")


def reproduce(alg: str, store_url: str, *, quick: bool = False, scheduler: str | None = None, workdir: Path | None = None) -> dict:
    from radarflow.flows.sweeps import run_sweep

    sweep_id = f"reproduce-{alg}{'-quick' if quick else ''}"
    workdir = workdir or Path(".cache")
    workdir.mkdir(parents=True, exist_ok=True)
    spec = {"sweep_id": sweep_id, **_plan(alg, quick, workdir)}
    spec_path = workdir / f"{sweep_id}.yaml"
    spec_path.write_text(yaml.safe_dump(spec, sort_keys=False))
    run_sweep(spec_path, store_url, scheduler=scheduler, resume=True, progress=True)
    store = Store(store_url)
    table = {"hydra": analyse_hydra, "mpl": analyse_mpl, "muldar": analyse_muldar}[alg](store, sweep_id)
    out = {"algorithm": alg, "sweep_id": sweep_id, "quick": quick, "rows": table}
    store.loc.write_json(out, "results", "reproduce", f"{sweep_id}.json")
    return out


def _metrics(store: Store, sweep_id: str, metric: str) -> list[tuple]:
    """The sweep's rows of ``metric`` written by this code version (a store reused across code changes
    keeps older runs in the same sweep partition; they must not be pooled with the new ones)."""
    from radarflow.catalog.version import code_version

    con = rs.connect(store.loc)
    return con.execute(
        "SELECT experiment, trial, variant, target_id, value FROM metrics WHERE sweep_id = ? AND metric = ? "
        "AND code_version = ?",
        [sweep_id, metric, code_version()],
    ).fetchall()


def _truth_flags(store: Store, experiment: str) -> dict[tuple[str, str], dict]:
    ds = store.open(experiment)
    out = {}
    for t in json.loads(ds.attrs.get("truth", "[]")):
        for o in t["objects"]:
            out[(t["trial"], o["id"])] = o
    return out


def _row(name: str, est: tuple[float, float, float], paper: str, unit: str = "", target: str = "") -> dict[str, Any]:
    return {"quantity": name, "value": est[0], "ci95": [est[1], est[2]], "unit": unit, "paper": paper, "target": target}


def analyse_hydra(store: Store, sweep_id: str) -> list[dict]:
    rows = _metrics(store, sweep_id, "localization_error")
    flags: dict[str, dict] = {}
    errs: dict[str, list[float]] = {}
    held: dict[str, list[float]] = {}
    special: dict[str, list[float]] = {"fig9-h2-double": [], "fig11-c3-triple": []}
    for exp, trial, variant, tid, val in rows:
        if exp not in flags:
            flags[exp] = _truth_flags(store, exp)
        obj = flags[exp].get((trial, tid), {})
        if exp.startswith("hydra-fig12") and obj.get("beyond_fov"):
            errs.setdefault(variant, []).append(val)
        if exp.startswith("hydra-scene") and obj.get("beyond_fov"):
            held.setdefault(variant, []).append(val)
        if exp.startswith("hydra-fig9") and obj.get("beyond_fov") and variant == "double-bounce":
            special["fig9-h2-double"].append(val)
        if exp.startswith("hydra-fig11") and variant == "triple-bounce" and tid.lower().startswith("c3"):
            special["fig11-c3-triple"].append(val)
    out = []
    for v in ("baseline", "single-bounce", "double-bounce", "triple-bounce"):
        if v in errs:
            out.append(_row(f"median error beyond FoV, {v}", bootstrap_ci(errs[v]), "", "m", "fig12"))
            out.append(_row(f"p90 error beyond FoV, {v}", bootstrap_ci(errs[v], p90), "", "m", "fig12"))
    if "single-bounce" in errs and "double-bounce" in errs:
        out.append(_row("median single / double", ratio_ci(errs["single-bounce"], errs["double-bounce"]), "2x (target >= 2)"))
    if "single-bounce" in errs and "triple-bounce" in errs:
        out.append(_row("median single / triple", ratio_ci(errs["single-bounce"], errs["triple-bounce"]), "10x (target >= 5)"))
    prec = _metrics(store, sweep_id, "precision_0p3")
    for v in ("single-bounce", "double-bounce", "triple-bounce"):
        # NaN: no scored detection in that trial (e.g. single bounce finds only the reflectors)
        vals = [r[4] for r in prec if r[2] == v and r[0].startswith("hydra-fig12") and np.isfinite(r[4])]
        if vals:
            out.append(_row(f"precision@0.3 m, {v}", bootstrap_ci(vals, np.mean), "target >= 0.5"))
    out += heldout_rows(held, [r for r in prec if r[0].startswith("hydra-scene")])
    strict = _strict_precision(store, sweep_id)
    for v in ("double-bounce", "triple-bounce"):
        if strict.get(v):
            out.append(_row(f"precision@0.3 m counting reflector/wall detections as false, {v}",
                            bootstrap_ci(strict[v], np.mean), "(strict reading, for reference)"))
    for k, vals in special.items():
        if vals:
            out.append(_row(f"{k} error", bootstrap_ci(vals, np.median), "found within 0.3 m", "m"))
    out += fig12_geometry_rows(rows, _fig12_geometry(store, flags))
    out += fig17_rows(rows, {e: _fig17_key(store, e) for e in {r[0] for r in rows if r[0].startswith("hydra-fig17")}})
    out += _fig16_power_law(store, {r[0] for r in rows if r[0].startswith("hydra-fig14")})
    return out


def heldout_rows(errs: dict[str, list[float]], prec: list[tuple]) -> list[dict]:
    """The Fig. 12 statistics on the held-out open rooms (:func:`heldout_scenes`), every target beyond the FoV."""
    out = []
    for v in ("single-bounce", "double-bounce", "triple-bounce"):
        if v in errs:
            out.append(_row(f"held-out open rooms: median error, {v}", bootstrap_ci(errs[v]), "", "m", "heldout"))
            out.append(_row(f"held-out open rooms: p90 error, {v}", bootstrap_ci(errs[v], p90), "", "m", "heldout"))
            found = (np.asarray(errs[v]) < FIG12_FOUND_M).astype(float)
            out.append(_row(f"held-out open rooms (n={len(found)}): found within {FIG12_FOUND_M} m, {v}",
                            bootstrap_ci(found, np.mean), "", "", "heldout"))
    for v, paper in (("double-bounce", "2x (Fig. 12's target >= 2)"), ("triple-bounce", "10x (Fig. 12's target >= 5)")):
        if "single-bounce" in errs and v in errs:
            out.append(_row(f"held-out open rooms: median single / {v.split('-')[0]}",
                            ratio_ci(errs["single-bounce"], errs[v]), paper, "", "heldout"))
    for v in ("double-bounce", "triple-bounce"):
        vals = [r[4] for r in prec if r[2] == v and np.isfinite(r[4])]
        if vals:
            out.append(_row(f"held-out open rooms: precision@0.3 m, {v}", bootstrap_ci(vals, np.mean),
                            "target >= 0.5", "", "heldout"))
    return out


FIG12_FOUND_M = 0.5  # "found": Fig. 13(a)-(c) colour the grid by sub-0.5 m error


def _fig12_geometry(store: Store, flags: dict[str, dict]) -> dict[tuple[str, str, str], tuple[int, float]]:
    """``(experiment, trial, target) -> (setup, azimuth of the target in the radar's frame, deg)`` for Fig. 12."""
    out = {}
    for exp, objs in flags.items():
        m = re.match(r"hydra-fig12-setup(\d)", exp)
        if not m:
            continue
        ds = store.open(exp)
        xy = np.asarray(ds["pose_xy"].values, float).reshape(-1, 2)[0]
        yaw = float(np.asarray(ds["pose_yaw_deg"].values, float).ravel()[0])
        for (trial, tid), o in objs.items():
            if o.get("beyond_fov"):
                local = global_to_local(np.array([[o["x"], o["y"]]], float), xy, yaw)[0]
                out[(exp, trial, tid)] = (int(m.group(1)), float(np.degrees(np.arctan2(local[1], local[0]))))
    return out


def fig12_geometry_rows(rows: list[tuple], geometry: dict[tuple[str, str, str], tuple[int, float]]) -> list[dict]:
    """Fig. 12 errors split by where the human stands, so that a reader sees where each order can work.

    ``rows`` are ``(experiment, trial, variant, target_id, error)``; ``geometry``
    maps the beyond-FoV targets to ``(setup, azimuth in the radar frame)``.
    Groups: setups 1 and 2 (around the corner: no direct leg between the human
    and the radar, so no double-bounce path), and setup 3 split into *in front*
    (|azimuth| < 80 deg: radar -> trashcan -> human -> radar exists), *beside*
    (80-100 deg: the human's return arrives at endfire, through the element
    pattern's floor) and *behind* (> 100 deg: only the triple bounce via the
    trashcan, whose one anchor pair gives a circle, section 4.2).  Per group:
    the median error per order and the fraction found within 0.5 m.
    """
    groups: dict[tuple[str, str], list[float]] = {}
    for exp, trial, variant, tid, val in rows:
        g = geometry.get((exp, trial, tid))
        if g is None or variant not in ("single-bounce", "double-bounce", "triple-bounce"):
            continue
        setup, az = g
        if setup != 3:
            where = f"setup {setup}, around the corner"
        else:
            where = "setup 3, " + ("in front" if abs(az) < 80 else "beside" if abs(az) <= 100 else "behind")
        groups.setdefault((where, variant), []).append(val)
    out = []
    for where in sorted({w for w, _ in groups}):
        for v in ("single-bounce", "double-bounce", "triple-bounce"):
            vals = groups.get((where, v))
            if not vals:
                continue
            n = len(vals)
            out.append(_row(f"fig12 {where} (n={n}): median error, {v}", bootstrap_ci(vals), "", "m", "fig12"))
            if v != "single-bounce":
                found = [float(x < FIG12_FOUND_M) for x in vals]
                out.append(_row(f"fig12 {where} (n={n}): found within {FIG12_FOUND_M:g} m, {v}", bootstrap_ci(found, np.mean),
                                "Fig. 13(a)-(c): sub-0.5 m in more grid locations"))
    return out


def _strict_precision(store: Store, sweep_id: str) -> dict[str, list[float]]:
    """Fig. 12 precision at 0.3 m with every non-target detection a false alarm (the stored metric leaves
    out detections of reflectors and walls, SPEC's "not scored" objects)."""
    from radarflow.catalog.version import code_version
    from radarflow.ops.metrics import outline_points, precision_recall, targets

    con = rs.connect(store.loc)
    dets = con.execute("SELECT experiment, trial, variant, \"order\", x_m, y_m FROM detections WHERE sweep_id = ? "
                       "AND experiment LIKE 'hydra-fig12%' AND variant <> 'baseline' AND code_version = ?",
                       [sweep_id, code_version()]).fetchall()
    by: dict[tuple[str, str], list[tuple]] = {}
    for exp, trial, _v, order, x, y in dets:
        by.setdefault((exp, trial), []).append((order, x, y))
    out: dict[str, list[float]] = {}
    truth_cache: dict[str, dict] = {}
    for (exp, trial), ds_ in by.items():
        if exp not in truth_cache:
            truth_cache[exp] = {t["trial"]: t["objects"] for t in json.loads(store.open(exp).attrs.get("truth", "[]"))}
        tg = targets(truth_cache[exp].get(trial, []), beyond_fov=True)
        if not tg:
            continue
        for v, k in (("double-bounce", 2), ("triple-bounce", 3)):
            xy = np.array([(x, y) for o, x, y in ds_ if o <= k], float).reshape(-1, 2)
            prec, _ = precision_recall([outline_points(o) for o in tg], xy)
            if np.isfinite(prec):
                out.setdefault(v, []).append(prec)
    return out


def _fig17_key(store: Store, exp: str) -> tuple[str, int, float] | None:
    m = re.search(r"Fig\. 17 \((\w+)\): (\d+) reflectors, sweep \+-([\d.]+) deg", store.open(exp).attrs.get("description", ""))
    return (m.group(1), int(m.group(2)), float(m.group(3))) if m else None


def fig17_rows(rows: list[tuple], keys: dict[str, tuple[str, int, float] | None]) -> list[dict]:
    """Fig. 17(b)-(c): Hydra's error over the 18 human positions, by reflector count and sweep.

    ``rows`` are ``(experiment, trial, variant, target_id, error)``; ``keys``
    maps each Fig. 17 experiment to ``(layout, reflectors, sweep half-width)``.

    Section 5.4 processes only up to double bounce ("for ease of evaluation"),
    so the paper's figure is the ``double-bounce`` variant (orders <= 2); the
    rows for all three orders (``triple-bounce``) follow it.
    """
    groups: dict[tuple, list[float]] = {}
    for exp, _trial, variant, _tid, val in rows:
        if exp.startswith("hydra-fig17") and variant in ("double-bounce", "triple-bounce"):
            key = keys.get(exp)
            if key:
                groups.setdefault((variant, *key), []).append(val)
    out = []
    for variant, tag in (("double-bounce", "orders <= 2, as the paper"), ("triple-bounce", "orders <= 3")):
        for layout, what, paper in (("count", "reflectors", "Fig. 17(b): error falls with more reflectors"),
                                    ("sweep", "sweep", "Fig. 17(c): error falls with a wider sweep")):
            g = sorted((k[1:], v) for k, v in groups.items() if k[0] == variant and k[1] == layout)
            for (_, n, half), vals in g:
                label = f"{n} reflectors" if layout == "count" else f"sweep +-{half:g} deg"
                out.append(_row(f"fig17 median error ({tag}), {label}", bootstrap_ci(vals), paper, "m", "fig17"))
            if len(g) >= 2:
                (k_lo, v_lo), (k_hi, v_hi) = g[0], g[-1]
                lo = f"{k_lo[1]}" if layout == "count" else f"+-{k_lo[2]:g}"
                hi = f"{k_hi[1]}" if layout == "count" else f"+-{k_hi[2]:g}"
                out.append(_row(f"fig17 median error ({tag}) {what} {lo} / {hi}", ratio_ci(v_lo, v_hi),
                                paper + " (target > 1)"))
    return out


def _fig16_power_law(store: Store, experiments: set[str]) -> list[dict]:
    """Fig. 16(a): the double-bounce RSS against ``d_DB = (X + Y + |human|) / 2`` and its power-law exponent.

    For each trial of the Fig. 14(a) setup (reflector at X on boresight, the
    human at (2 sqrt 2 m, -45 deg)) the trial ``human-only`` is subtracted
    from the averaged IF vectors, which leaves the paths through the
    reflector: otherwise the human's own single-bounce return (through the
    transmit sidelobe) leaks into the eq. (9) map along its iso-delay ellipse
    and swamps the double-bounce value.  The RSS is then the peak of
    ``|sigma_{p;p'}|^2`` (eq. 9, exact twin, Hann window) with ``p`` the
    reflector's true position and ``p'`` within 0.3 m of the human (its glint
    point is not its centre), as the paper normalises by the known geometry.
    The exponent is the least-squares slope of log RSS on log d_DB; the
    simulator's own law (per-leg spreading, amplitude ``1 / (X Y |human|)``)
    fitted the same way is reported beside it, and the paper's ``d_DB^-4``.
    """
    from radarflow.ops.multibounce import Chirp, Elements, double_bounce
    from radarflow.ops.range import cell_if_vectors

    out = []
    for exp in sorted(experiments):
        ds = store.open(exp)
        truth = {t["trial"]: {o["id"]: o for o in t["objects"]} for t in json.loads(ds.attrs.get("truth", "[]"))}
        trials = [str(t) for t in ds["trial"].values]
        if "human-only" not in trials:
            continue

        def cell_of(trial: str, ds: xr.Dataset = ds) -> xr.Dataset:
            return ds.sel(radar=ds["radar"].values[0], pose=ds["pose"].values[0],
                          orientation=ds["orientation"].values[0], trial=trial)

        y_h, _ = cell_if_vectors(cell_of("human-only"), window="hann")
        kind = None
        d_db, rss, law = [], [], []
        for trial in trials:
            objs = truth.get(trial, {})
            if "reflector" not in objs or "human" not in objs:
                continue
            kind = objs["reflector"].get("kind", kind)
            cell = cell_of(trial)
            pose = np.asarray(cell["pose_xy"].values, float).reshape(2)
            yaw = float(cell["pose_yaw_deg"]) + float(cell["orientation"])
            refl = global_to_local(np.array([[objs["reflector"]["x"], objs["reflector"]["y"]]]), pose, yaw)
            hum = global_to_local(np.array([[objs["human"]["x"], objs["human"]["y"]]]), pose, yaw)
            y, _ = cell_if_vectors(cell, window="hann")
            el = Elements(np.asarray(cell["tx_pos"].transpose("tx", "xy").values, float),
                          np.asarray(cell["rx_pos"].transpose("rx", "xy").values, float))
            w = np.asarray(cell["tx_weights"].transpose("tx_config", "tx").values, complex)[0]
            f0 = float(np.atleast_1d(cell["start_freq_hz"].values)[0])
            chirp = Chirp(f0, float(cell["slope_hz_per_s"]), float(cell["sample_rate_hz"]), float(cell["adc_start_s"]),
                          int(cell.sizes["sample"]))
            g = np.linspace(-0.3, 0.3, 13)
            gx, gy = np.meshgrid(g, g)
            near = np.hypot(gx, gy).ravel() <= 0.3
            pts = hum + np.stack([gx.ravel(), gy.ravel()], -1)[near]
            sigma = double_bounce(y[0] - y_h[0], w, el, chirp, pts, refl, method="exact", average=True)
            x_, y_, h_ = (float(np.hypot(*refl[0])), float(np.hypot(*(refl[0] - hum[0]))), float(np.hypot(*hum[0])))
            d_db.append(0.5 * (x_ + y_ + h_))
            rss.append(float(np.max(np.abs(sigma)) ** 2))
            law.append((x_ * y_ * h_) ** -2.0)
        if len(d_db) >= 3:
            ld = np.log10(d_db)
            fit = np.polyfit(ld, np.log10(rss), 1)
            slope_sim = float(np.polyfit(ld, np.log10(law), 1)[0])
            resid = np.log10(rss) - np.polyval(fit, ld)
            slope = float(fit[0])
            out.append(_row(f"fig16a double-bounce RSS exponent, {kind}", (slope, slope, slope),
                            f"d^-4 (simulator's per-leg law fitted the same way: d^{slope_sim:.2f}; "
                            f"fit rms {10 * float(np.sqrt(np.mean(resid ** 2))):.1f} dB, "
                            f"d_DB {min(d_db):.2f}-{max(d_db):.2f} m)"))
    return out


def analyse_mpl(store: Store, sweep_id: str) -> list[dict]:
    rows = _metrics(store, sweep_id, "chamfer")
    groups: dict[tuple, list[float]] = {}
    counts = _metrics(store, sweep_id, "detections")
    for exp, _trial, variant, _tid, val in rows:
        if variant != "mpl":
            continue
        groups.setdefault(_mpl_key(store, exp), []).append(val)
    out = []
    for key in sorted(groups):
        out.append(_row(f"p90 chamfer {key[0]}, {key[1]} positions, rotation={key[2]}", bootstrap_ci(groups[key], p90), "", "m"))
    for env in ("los", "wall"):
        g = {k[1:]: v for k, v in groups.items() if k[0] == env}
        if (3, False) in g and (5, False) in g:
            out.append(_row(f"{env}: p90 3 pos / 5 pos", ratio_ci(g[(3, False)], g[(5, False)], p90), "1.42x (target >= 1.3)"))
        if (3, False) in g and (3, True) in g:
            out.append(_row(f"{env}: p90 3 pos / 3 pos + rotation", ratio_ci(g[(3, False)], g[(3, True)], p90), "1.22x (target >= 1.15)"))
        if (3, False) in g and (5, True) in g:
            out.append(_row(f"{env}: p90 3 pos / 5 pos + rotation", ratio_ci(g[(3, False)], g[(5, True)], p90), "2.19x (target >= 1.8)"))
    los = [v for k, vs in groups.items() if k[0] == "los" for v in vs]
    wall = [v for k, vs in groups.items() if k[0] == "wall" for v in vs]
    if los and wall:
        out.append(_row("p90 wall / line of sight", ratio_ci(wall, los, p90), "target <= 1.5"))
    errs = []
    for exp, trial, variant, _tid, val in counts:
        if variant == "mpl":
            n_true = sum(1 for (t, _), o in _truth_flags(store, exp).items() if t == trial and o.get("role", "target") == "target")
            errs.append(abs(val - n_true))
    if errs:
        out.append(_row("person-count error |estimated - true|", bootstrap_ci(errs, np.mean), ""))
    return out


def _mpl_key(store: Store, exp: str) -> tuple:
    ds = store.open(exp)
    positions = int(ds.sizes["pose"])
    rotation = int(ds.sizes["orientation"]) > 1
    env = "wall" if exp.startswith("ttw-wall") else "los"
    return (env, positions, rotation)


def analyse_muldar(store: Store, sweep_id: str) -> list[dict]:
    rows = _metrics(store, sweep_id, "chamfer_sq")
    by: dict[str, dict[str, list[float]]] = {}
    for exp, trial, variant, _tid, val in rows:
        mat = _material(store, exp, trial)
        by.setdefault(mat, {}).setdefault(variant, []).append(val)
    paper = {"metal": "72.62%", "plastic": "81.03%", "wood": "69.47%", "fabric": "68.47%", "drywall": "42.38%"}
    out = []
    reductions = []
    for mat in sorted(by):
        d = by[mat]
        if "mono" in d and "muldar" in d:
            r = ratio_ci(d["muldar"], d["mono"], np.mean)
            red = (1 - r[0], 1 - r[2], 1 - r[1])
            if mat in paper:  # the paper's average is over the five planar materials
                reductions.append(red[0])
            out.append(_row(f"{mat}: 1 - mean(MULDAR)/mean(Mono) chamfer_sq", red, paper.get(mat, ""), "1"))
        if "multi" in d and "muldar" in d:
            r = ratio_ci(d["muldar"], d["multi"], np.mean)
            out.append(_row(f"{mat}: mean(MULDAR)/mean(Multi) chamfer_sq", r, "MULDAR below Multi", "1"))
    if reductions:
        out.append(_row(f"average reduction over the {len(reductions)} planar materials", (float(np.mean(reductions)),) * 3, "66.79% (authors' files ~59%; target >= 50%)", "1"))
    out += _muldar_ghost(store, sweep_id)
    return out


def _muldar_ghost(store: Store, sweep_id: str, radius_m: float = 0.1) -> list[dict]:
    """Section 6.5 on the ``muldar-ghost`` scene: per variant, the point-cloud detections within
    ``radius_m`` of the monostatic double-bounce ghost (:data:`GHOST_XY`) and the strongest score there
    relative to the variant's maximum (Mono sees the ghost; MULDAR should not)."""
    from radarflow.catalog.version import code_version
    from radarflow.ops.scenarios_muldar import GHOST_XY

    con = rs.connect(store.loc)
    dets = con.execute("SELECT variant, x_m, y_m, score FROM detections WHERE sweep_id = ? "
                       "AND experiment LIKE 'muldar-ghost%' AND code_version = ?", [sweep_id, code_version()]).fetchall()
    out = []
    for v in ("mono", "multi", "muldar"):
        d = np.array([(x, y, sc) for vv, x, y, sc in dets if vv == v], float).reshape(-1, 3)
        if not len(d):
            continue
        near = np.hypot(d[:, 0] - GHOST_XY[0], d[:, 1] - GHOST_XY[1]) <= radius_m
        peak = float(d[near, 2].max() / d[:, 2].max()) if near.any() else 0.0
        out.append(_row(f"ghost: {v} detections within {radius_m:g} m of the ghost (of {len(d)})",
                        (float(near.sum()),) * 3, "section 6.5: in Mono, gone in MULDAR", ""))
        out.append(_row(f"ghost: {v} peak score there / {v} max", (peak,) * 3, "", ""))
    return out


def _material(store: Store, exp: str, trial: str) -> str:
    for (t, _), o in _truth_flags(store, exp).items():
        if t == trial and o.get("role", "target") == "target" and o.get("material"):
            return o["material"] if exp.startswith("muldar-planar") else f"{exp.split('-s')[0]}:{o['material']}"
    return exp.split("-s")[0]


def format_table(out: dict) -> str:
    lines = [f"{out['algorithm']} reproduction ({'quick' if out['quick'] else 'full'}; sweep {out['sweep_id']})"]
    for r in out["rows"]:
        lo, hi = r["ci95"]
        paper = f"  paper: {r['paper']}" if r["paper"] else ""
        lines.append(f"  {r['quantity']:<58} {r['value']:>9.4g}  [{lo:.4g}, {hi:.4g}] {r['unit']:<2}{paper}".rstrip())
    return "\n".join(lines)
