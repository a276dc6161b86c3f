"""``radarflow reproduce hydra|mpl|muldar [--quick]``: the papers' headline comparisons on simulated scenes.

Each plan is a sweep (scenarios simulated into the store, cached by parameters)
run on Prefect + Dask like any other; the analysis then reads the Parquet
metrics back with DuckDB, computes the papers' statistics with bootstrap
intervals and prints them next to the papers' numbers.  The table is also
written to ``<store>/results/reproduce/<algorithm>[-quick].json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from radarflow.catalog import results as rs
from radarflow.catalog.store import Store
from radarflow.ops.stats import bootstrap_ci, p90, ratio_ci


def _plan(alg: str, quick: bool) -> dict:
    if alg == "hydra":
        grid = {"grid_step_m": "1.0"} if quick else {}
        seeds = [0] if quick else [0, 1]
        exps = [{"scenario": f"hydra-fig12-setup{k}", "seeds": seeds, "set": grid} for k in (1, 2, 3)]
        exps += [{"scenario": "hydra-fig9", "seeds": seeds}, {"scenario": "hydra-fig11", "seeds": seeds}]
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
                        exps.append({"scenario": f"ttw-{env}", "seeds": [seed], "set": sets})
        return {"algorithm": "mpl", "experiments": exps}
    if alg == "muldar":
        angles = "-40,-20,0,20,40" if quick else "-45:45:5"
        exps = [{"scenario": "muldar-planar", "seeds": [0], "set": {"material": m, "angles": angles}}
                for m in ("metal", "plastic", "wood", "fabric", "drywall")]
        if not quick:
            exps += [{"scenario": "muldar-curve", "seeds": [0]}, {"scenario": "muldar-objects", "seeds": [0]}]
        return {"algorithm": "muldar", "experiments": exps}
    raise ValueError(f"unknown algorithm {alg!r}; valid: hydra, mpl, muldar")


def reproduce(alg: str, store_url: str, *, quick: bool = False, scheduler: str | None = None, workdir: Path | None = None) -> dict:
    from radarflow.flows.sweeps import run_sweep

    sweep_id = f"reproduce-{alg}{'-quick' if quick else ''}"
    spec = {"sweep_id": sweep_id, **_plan(alg, quick)}
    workdir = workdir or Path(".cache")
    workdir.mkdir(parents=True, exist_ok=True)
    spec_path = workdir / f"{sweep_id}.yaml"
    spec_path.write_text(yaml.safe_dump(spec, sort_keys=False))
    run_sweep(spec_path, store_url, scheduler=scheduler, resume=True, progress=True)
    store = Store(store_url)
    table = {"hydra": analyse_hydra, "mpl": analyse_mpl, "muldar": analyse_muldar}[alg](store, sweep_id)
    out = {"algorithm": alg, "sweep_id": sweep_id, "quick": quick, "rows": table}
    store.loc.write_json(out, "results", "reproduce", f"{sweep_id}.json")
    return out


def _metrics(store: Store, sweep_id: str, metric: str) -> list[tuple]:
    con = rs.connect(store.loc)
    return con.execute(
        "SELECT experiment, trial, variant, target_id, value FROM metrics WHERE sweep_id = ? AND metric = ?",
        [sweep_id, metric],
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
    special: dict[str, list[float]] = {"fig9-h2-double": [], "fig11-c3-triple": []}
    for exp, trial, variant, tid, val in rows:
        if exp not in flags:
            flags[exp] = _truth_flags(store, exp)
        obj = flags[exp].get((trial, tid), {})
        if exp.startswith("hydra-fig12") and obj.get("beyond_fov"):
            errs.setdefault(variant, []).append(val)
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
        vals = [r[4] for r in prec if r[2] == v and r[0].startswith("hydra-fig12")]
        if vals:
            out.append(_row(f"precision@0.3 m, {v}", bootstrap_ci(vals, np.mean), "target >= 0.5"))
    for k, vals in special.items():
        if vals:
            out.append(_row(f"{k} error", bootstrap_ci(vals, np.median), "found within 0.3 m", "m"))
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
        lines.append(f"  {r['quantity']:<58} {r['value']:>9.4g}  [{lo:.4g}, {hi:.4g}] {r['unit']:<2}  paper: {r['paper']}")
    return "\n".join(lines)
