"""``make demo``: the main job on the embedded default store, end to end.

1. simulate three scenes with the physics simulator, written as the radars' real raw files
   (TI cascade for Hydra Fig. 9, XeThru X4 through a brick wall, three AWR2243BOOST MulDar
   recordings of a metal board);
2. ingest them through the real ingest path into ``<out>/store`` (zarr v3 + ledger);
3. run Hydra, MPL and MULDAR as Prefect flows, writing maps to the store and detections and
   metrics to Parquet;
4. query the results with DuckDB and draw the maps with truth (PNG files under ``<out>/plots``).

It also exports the Hydra experiment and re-imports it (``format: native``), the lab-to-lab path.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from radarflow.flows import prefect_offline_defaults

SCENES = [
    ("hydra", "hydra-fig9", {}),
    ("mpl", "ttw-wall", {"positions": "3", "duration_s": "20"}),
    ("muldar", "muldar-planar", {"material": "metal", "angles": "0,30"}),
]


def _experiment_name(manifest: Path) -> str:
    return yaml.safe_load(manifest.read_text())["experiment"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="demo-out", help="working folder (raw files, store, plots)")
    args = ap.parse_args(argv)
    prefect_offline_defaults()

    from radarflow.catalog import results as rs
    from radarflow.catalog.store import Store
    from radarflow.catalog.version import code_version
    from radarflow.flows.engine import run_algorithm
    from radarflow.flows.plots import plot_product
    from radarflow.flows.simulate import simulate

    out = Path(args.out)
    store = Store(out / "store")
    ran = []
    for alg, scenario, overrides in SCENES:
        raw = out / "raw" / scenario
        manifest = raw / "experiment.yaml"
        if not manifest.exists():
            print(f"[simulate] {scenario} {overrides or ''}")
            simulate(scenario, raw, seed=0, overrides=overrides)
        name = _experiment_name(manifest)
        print(f"[ingest]   {store.ingest(manifest).message}")
        print(f"[run]      {alg} on {name} (Prefect flow) ...")
        res = run_algorithm(store.loc.url, alg, name, {}, sweep_id="demo")
        ran.append((alg, name, res))
        for p in plot_product(store, alg, name, out / "plots"):
            print(f"[plot]     {p}")

    hydra_name = ran[0][1]
    exported = out / f"{hydra_name}-export.zip"
    if not exported.exists():
        store.export(hydra_name, exported)
    native = out / "native-import.yaml"
    native.write_text(
        yaml.safe_dump({"experiment": f"{hydra_name}-copy", "kind": "fmcw", "captures": [{"format": "native", "path": exported.name}]})
    )
    print(f"[export]   {exported} -> [ingest] {store.ingest(native).message}")

    print("\ncatalog:")
    for name in store.experiments():
        info = store.show(name)
        print(f"  {name:<34} {info['kind']:<5} {info['n_captured']}/{info['n_cells']} cells")
    con = rs.connect(store.loc)
    print("\nresults (DuckDB over the Parquet tables, sweep_id=demo, this code version):")
    # a rerun after a code change adds rows under new run keys (SPEC's run_key holds the code version)
    rows = con.execute(
        """SELECT experiment, trial, variant, metric, target_id, round(value, 4)
           FROM metrics WHERE sweep_id = 'demo' AND code_version = ?
             AND metric IN ('localization_error', 'chamfer', 'chamfer_sq', 'detections', 'precision_0p3')
           ORDER BY experiment, metric, trial, variant, target_id""", [code_version()]
    ).fetchall()
    for r in rows:
        print("  " + "  ".join(f"{v!s:<{w}}" for v, w in zip(r, (24, 6, 20, 18, 6, 8))))
    print(f"\nstore: {store.loc.url}   plots: {out / 'plots'}")
    print(f"next: .venv/bin/radarflow results summary --store {store.loc.url}")


if __name__ == "__main__":
    main()
