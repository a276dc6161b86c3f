"""Benchmark: ingest of a ~2 GB DCA1000 capture through the real store (issue 3 target).

Generates the capture (the generator of ``bench_dca1000_read.py``), then in the
same run measures ``cp`` of the file (the reference) and ``Store.ingest`` of a
manifest naming it, in a child process that reports its own peak RSS
(``getrusage(RUSAGE_SELF)``; the time includes its interpreter start-up and imports).  Ingest includes probing, sha256 of the source
for the ledger, int16 -> complex64 conversion and zarr v3 writes (zstd).

Prints one JSON line; exits 1 when a target is missed (>= 100 MB/s of raw
input, peak RSS <= 1 GB).  Usage: ``python benchmarks/bench_ingest.py [--size-gb 2]``
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml


def _generator():
    spec = importlib.util.spec_from_file_location("bench_dca1000_read", Path(__file__).with_name("bench_dca1000_read.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.generate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-gb", type=float, default=2.0)
    ap.add_argument("--min-mb-s", type=float, default=100.0)
    ap.add_argument("--max-rss-gb", type=float, default=1.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="rf-bench-ingest-") as tmp:
        raw = Path(tmp) / "raw"
        raw.mkdir()
        path, n_frame = _generator()(raw, args.size_gb, False)
        size = path.stat().st_size
        (raw / "experiment.yaml").write_text(yaml.safe_dump({
            "experiment": "bench-ingest", "kind": "fmcw",
            "radars": [{"name": "r0", "model": "ti-awr1843boost", "poses": [{"x": 0.0, "y": 0.0, "yaw_deg": 90.0}]}],
            "captures": [{"radar": "r0", "pose": 0, "trial": "t000", "format": "ti-dca1000", "path": path.name,
                          "options": {"mmwave_json": "cap.mmwave.json"}}],
        }))
        t0 = time.perf_counter()
        shutil.copyfile(path, Path(tmp) / "copy.bin")
        cp_s = time.perf_counter() - t0
        (Path(tmp) / "copy.bin").unlink()
        # the ingest child reports its own peak RSS (RUSAGE_CHILDREN would include the generator's mapping)
        code = (
            "import sys, resource; from radarflow.catalog.store import Store\n"
            "print(Store(sys.argv[2]).ingest(sys.argv[1]).message, file=sys.stderr)\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
        )
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", code, str(raw / "experiment.yaml"), str(Path(tmp) / "store")],
                             check=True, capture_output=True, text=True)
        ingest_s = time.perf_counter() - t0
        rss_gb = int(res.stdout.split()[-1]) * 1024 / 2**30
    mb_s = size / 1e6 / ingest_s
    out = {
        "benchmark": "ingest_dca1000", "raw_bytes": size, "frames": n_frame, "ingest_s": round(ingest_s, 2),
        "raw_input_mb_s": round(mb_s, 1), "cp_s": round(cp_s, 2), "ingest_over_cp": round(ingest_s / cp_s, 2),
        "peak_rss_gb": round(rss_gb, 3), "targets": {"raw_input_mb_s": f">= {args.min_mb_s}", "peak_rss_gb": f"<= {args.max_rss_gb}"},
    }
    ok = mb_s >= args.min_mb_s and rss_gb <= args.max_rss_gb
    out["pass"] = ok
    print(json.dumps(out))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
