"""Reproduce the TTW paper's configuration comparison (Fig. 3) on simulated scenes, no store needed.

For every seed, one scene (3-5 seated people, cycling with the seed) is
simulated in all eight settings: line of sight / 25 cm brick wall x 3 / 5
positions x without / with 12 x 30 deg rotation (the same people in every
setting of a seed), localized with the default :class:`MplParams`, and scored
with the Chamfer distance (eq. 8).  Through the wall, the default run gives
the algorithm the wall it looks through (``--wall known``): the front face from
the scene (y = 1.2 m), the paper's 25 cm thickness and the assumed
``MplParams.wall_eps_r`` (3.0; the scene's own value, so this is the known-wall
case: ``--param wall_eps_r=4.5`` shows a mismatched assumption); the paper's
algorithm has no wall compensation, and its figures (``no_wall_compensation``,
the same localizations without it) are reported next to them.  ``--wall none``
scores the uncompensated run.  Prints a JSON report: per setting and per
configuration (LOS and wall pooled, as the paper's Fig. 3 curves) the
90th-percentile Chamfer with a bootstrap 95 % interval over seeds, the mean
person-count error, the paper's ratios next to ours, the
sigma-superposition baseline and (with ``--param beam_weighted=true``) the
beam-weighted variant.

Usage: ``python benchmarks/repro_mpl.py [--seeds 20] [--first-seed 0] [--param key=value ...] [--out FILE]
[--pool FILE ...]``.  ``--first-seed 100`` evaluates the held-out seeds 100.. on which defaults were chosen;
``--out`` also stores the per-run rows, and ``--pool`` adds the rows of earlier ``--out`` files (disjoint
seeds, same parameters) to this run's before the statistics.
Exits non-zero when a ratio misses the project's target.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from radarflow.ops.metrics import chamfer
from radarflow.ops.mpl import MplParams, mpl_localize
from radarflow.ops.scenarios_ttw import build_ttw, simulated_dataset, truth_xy

CONFIGS = {"3pos": ("3", "false"), "3pos+rot": ("3", "true"), "5pos": ("5", "false"), "5pos+rot": ("5", "true")}
PAPER = {"5pos vs 3pos": 1.42, "3pos+rot vs 3pos": 1.22, "5pos+rot vs 3pos": 2.19}
TARGET = {"5pos vs 3pos": 1.3, "3pos+rot vs 3pos": 1.15, "5pos+rot vs 3pos": 1.8}


def p90_ci(values: np.ndarray, rng: np.random.Generator, n_boot: int = 2000) -> tuple[float, float, float]:
    v = np.asarray(values, float)
    boots = np.percentile(rng.choice(v, size=(n_boot, len(v)), replace=True), 90, axis=1)
    return float(np.percentile(v, 90)), float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))


def known_wall_distance(exp) -> float:
    """The front face of the scene's wall along the radar's boresight (orientation 0), from the manifest."""
    for t in exp.manifest["truth"]:
        for o in t["objects"]:
            if o.get("id") == "wall":
                yaw = np.deg2rad(exp.manifest["radars"][0]["poses"][0]["yaw_deg"])
                return float(np.dot([np.cos(yaw), np.sin(yaw)], o["points"][0]))
    raise KeyError("the experiment has no wall object in its truth")


def run(seeds: int, params: MplParams, duration_s: float, wall_known: bool = True, first_seed: int = 0,
        pooled: list[dict] | None = None) -> dict:
    rows = list(pooled or [])
    for seed in range(first_seed, first_seed + seeds):
        people = 3 + seed % 3
        for wall in (False, True):
            for cfg, (npos, rot) in CONFIGS.items():
                exp = build_ttw(seed, {"positions": npos, "rotation": rot, "people": str(people),
                                       "duration_s": str(duration_s)}, wall=wall)
                ds = simulated_dataset(exp)
                tr = truth_xy(exp, "t000")
                plain = mpl_localize(ds.sel(trial="t000"), params)
                res = plain
                if wall and wall_known:
                    pw = params.model_copy(update={"wall_distance_m": known_wall_distance(exp), "wall_thickness_m": 0.25})
                    res = mpl_localize(ds.sel(trial="t000"), pw)
                out = [(v, res) for v in sorted({d.variant for d in res.detections} | {"mpl", "sigma-superposition"})]
                out.append(("mpl-no-wall-compensation", plain))
                for variant, r in out:
                    v_in = "mpl" if variant == "mpl-no-wall-compensation" else variant
                    det = np.array([[d.x_m, d.y_m] for d in r.by_variant(v_in)]).reshape(-1, 2)
                    rows.append({"seed": seed, "wall": wall, "config": cfg, "variant": variant, "people": people,
                                 "chamfer": chamfer(tr, det), "count_error": abs(len(det) - people),
                                 "signed_count_error": len(det) - people})
    out = summarise(rows)
    out["rows"] = rows
    return out


def summarise(rows: list[dict]) -> dict:
    rng = np.random.default_rng(0)
    out: dict = {"settings": {}, "configs": {}, "baseline": {}, "no_wall_compensation": {}}
    pairs = [("mpl", "configs"), ("sigma-superposition", "baseline"), ("mpl-no-wall-compensation", "no_wall_compensation")]
    if any(r["variant"] == "mpl-beam" for r in rows):
        out["beam_weighted"] = {}
        pairs.append(("mpl-beam", "beam_weighted"))
    for variant, key in pairs:
        for cfg in CONFIGS:
            sel = [r for r in rows if r["config"] == cfg and r["variant"] == variant]
            ch = np.array([r["chamfer"] for r in sel])
            p90, lo, hi = p90_ci(ch, rng)
            out[key][cfg] = {"p90_m": round(p90, 4), "ci95_m": [round(lo, 4), round(hi, 4)],
                             "median_m": round(float(np.median(ch)), 4),
                             "count_error": round(float(np.mean([r["count_error"] for r in sel])), 3),
                             "signed_count_error": round(float(np.mean([r["signed_count_error"] for r in sel])), 3),
                             "per_seed_m": [round(float(v), 4) for v in ch]}
            if variant == "mpl":
                for wall in (False, True):
                    s2 = [r for r in sel if r["wall"] == wall]
                    c2 = np.array([r["chamfer"] for r in s2])
                    p, lo2, hi2 = p90_ci(c2, rng)
                    out["settings"][f"{'wall' if wall else 'los'}/{cfg}"] = {
                        "p90_m": round(p, 4), "ci95_m": [round(lo2, 4), round(hi2, 4)],
                        "median_m": round(float(np.median(c2)), 4),
                        "count_error": round(float(np.mean([r["count_error"] for r in s2])), 3)}
    ratios = _ratios(out["configs"], rows, "mpl")
    ci = _ratio_ci(rows, "mpl", rng)
    out["ratios"] = {k: {"ours": round(v, 3), "ci95": ci[k], "paper": PAPER.get(k), "target": TARGET.get(k, 1.5)}
                     for k, v in ratios.items()}
    out["ratios_no_wall_compensation"] = {k: round(v, 3) for k, v in
                                          _ratios(out["no_wall_compensation"], rows, "mpl-no-wall-compensation").items()}
    ok = all(ratios[k] >= t for k, t in TARGET.items()) and ratios["wall vs los (p90, want <= 1.5)"] <= 1.5
    out["targets_met"] = bool(ok)
    return out


def _ratios(c: dict, rows: list[dict], variant: str) -> dict:
    ratios = {
        "5pos vs 3pos": c["3pos"]["p90_m"] / c["5pos"]["p90_m"],
        "3pos+rot vs 3pos": c["3pos"]["p90_m"] / c["3pos+rot"]["p90_m"],
        "5pos+rot vs 3pos": c["3pos"]["p90_m"] / c["5pos+rot"]["p90_m"],
    }
    los = [r["chamfer"] for r in rows if r["variant"] == variant and not r["wall"]]
    wall = [r["chamfer"] for r in rows if r["variant"] == variant and r["wall"]]
    ratios["wall vs los (p90, want <= 1.5)"] = float(np.percentile(wall, 90) / np.percentile(los, 90))
    return ratios


def _ratio_ci(rows: list[dict], variant: str, rng: np.random.Generator, n_boot: int = 1000) -> dict:
    """95 % bootstrap intervals of the ratios, resampling seeds (a seed's eight settings stay together)."""
    seeds = sorted({r["seed"] for r in rows})
    by = {}
    for r in rows:
        if r["variant"] == variant:
            by.setdefault(r["seed"], []).append(r)
    boots: dict[str, list[float]] = {}
    for _ in range(n_boot):
        sample = [r for s in rng.choice(seeds, size=len(seeds), replace=True) for r in by[s]]
        c = {cfg: {"p90_m": float(np.percentile([r["chamfer"] for r in sample if r["config"] == cfg], 90))} for cfg in CONFIGS}
        for k, v in _ratios(c, sample, variant).items():
            boots.setdefault(k, []).append(v)
    return {k: [round(float(np.percentile(v, 2.5)), 3), round(float(np.percentile(v, 97.5)), 3)] for k, v in boots.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--pool", action="append", default=[], help="an earlier --out report whose rows are pooled in")
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--param", action="append", default=[], help="MplParams override key=value (JSON value)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--wall", choices=("known", "none"), default="known",
                    help="known: through the wall, localize with the scene's wall (module docstring); none: the paper's "
                         "algorithm without wall compensation")
    a = ap.parse_args(argv)
    kw = {}
    for p in a.param:
        k, v = p.split("=", 1)
        try:
            kw[k] = json.loads(v)
        except json.JSONDecodeError:
            kw[k] = v
    params = MplParams(**kw)
    mine = set(range(a.first_seed, a.first_seed + a.seeds))
    pooled: list[dict] = []
    for path in a.pool:
        with open(path) as f:
            old = json.load(f)
        if "rows" not in old:
            raise SystemExit(f"{path}: no 'rows' (written by an older repro_mpl.py); rerun it with --out")
        if old.get("params") != json.loads(params.model_dump_json()) or old.get("wall_compensation") != a.wall:
            raise SystemExit(f"{path}: its params/--wall differ from this run's; pool only runs of the same settings")
        clash = sorted(mine & {r["seed"] for r in old["rows"]})
        if clash:
            raise SystemExit(f"{path}: seeds {clash[:5]} are also in this run; pool disjoint seed ranges (--first-seed)")
        mine |= {r["seed"] for r in old["rows"]}
        pooled += old["rows"]
    t0 = time.perf_counter()
    rep = run(a.seeds, params, a.duration_s, wall_known=a.wall == "known", first_seed=a.first_seed, pooled=pooled)
    rows = rep.pop("rows")
    rep["wall_compensation"] = a.wall
    rep["seeds"] = sorted(mine)
    rep["params"] = json.loads(params.model_dump_json())
    rep["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(rep)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(json.dumps({**rep, "rows": rows}, indent=1))
    return 0 if rep["targets_met"] else 1


if __name__ == "__main__":
    sys.exit(main())
