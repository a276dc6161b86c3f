"""``make demo``: the main job on the embedded default store, end to end.

Steps: build a small synthetic experiment with the schema builders, write it
as a native-format file plus ``experiment.yaml``, ingest it through the real
ingest path into ``<out>/store`` and print the catalog.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from radarflow.catalog.store import Store
from radarflow.schemas.datasets import build_fmcw


def write_synthetic(folder: Path) -> Path:
    """Write a small synthetic FMCW experiment (native format) and its manifest; return the manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    ds = build_fmcw(experiment="demo-synthetic", trials=("t000", "t001"), n_frame=8, seed=1)
    ds.attrs["truth"] = json.dumps([{"trial": "t000", "objects": [{"id": "h1", "kind": "human", "x": 0.0, "y": 2.0}]}])
    native = folder / "demo-synthetic.zarr"
    if not native.exists():
        ds.to_zarr(native, mode="w", consolidated=False, zarr_format=3)
    manifest = folder / "experiment.yaml"
    manifest.write_text(
        yaml.safe_dump(
            {
                "experiment": "demo-synthetic",
                "kind": "fmcw",
                "description": "synthetic data from radarflow.schemas.build_fmcw",
                "captures": [{"format": "native", "path": native.name}],
            },
            sort_keys=False,
        )
    )
    return manifest


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="demo-out", help="working folder (raw files and the store)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    store = Store(out / "store")
    manifest = write_synthetic(out / "raw" / "demo-synthetic")
    print(store.ingest(manifest).message)
    for name in store.experiments():
        info = store.show(name)
        print(f"{name:<32} {info['kind']:<5} {info['n_captured']}/{info['n_cells']} cells  dims={info['dims']}")


if __name__ == "__main__":
    main()
