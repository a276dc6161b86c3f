"""Benchmark: one 13-beam Hydra cascade capture from the store to written detections (issue 5, item 6).

Workload: the ``hydra-fig10`` scenario (U-shaped staircase, around-corner
human, with its empty-scene background trial) simulated with 13 beams
(``beams=-60:60:10``, the scenario's other defaults) into a temporary folder
and ingested into a temporary store with :class:`radarflow.catalog.store.Store`.

Measured (one JSON line):

* ``in_process_ms_median``: :func:`radarflow.flows.runs.run_unit` of the
  capture cell (reads the cell and its background from the store, runs
  :func:`radarflow.ops.hydra.hydra_localize`, writes the product, detections
  and metrics Parquet) inside a running process, after one warm-up call
  (numba cache load), each repetition under its own ``sweep_id`` so every
  call writes; wall median, best and process CPU time;
* ``hydra_localize_ms_median``: the part of it that is the algorithm
  (``run_unit``'s own ``seconds``);
* ``prefect_flow_s``: one ``radarflow run hydra`` through
  :func:`radarflow.flows.engine.run_algorithm` (Prefect flow with one task) in
  the same process, and ``prefect_overhead_s`` = that minus the in-process
  median (flow start-up, task scheduling, the ephemeral API server's first
  start when it is the first flow of the process).

Exits 1 when the in-process median exceeds 1 s.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

TARGET_S = 1.0
SCENARIO = "hydra-fig10"
OVERRIDES = {"beams": "-60:60:10"}  # 13 beams


def _env(tmp: Path) -> None:
    os.environ.setdefault("PREFECT_HOME", str(tmp / "prefect"))
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_ENABLED", "true")
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="rf-bench-hydra-flow-") as tmp_s:
        tmp = Path(tmp_s)
        _env(tmp)
        import numpy as np

        from radarflow.catalog.store import Store
        from radarflow.flows.runs import plan_units, run_unit
        from radarflow.flows.simulate import simulate

        t0 = time.perf_counter()
        manifest = simulate(SCENARIO, tmp / "raw", seed=0, overrides=dict(OVERRIDES))
        sim_s = time.perf_counter() - t0
        store_url = str(tmp / "store")
        t0 = time.perf_counter()
        Store(store_url).ingest(manifest)
        ingest_s = time.perf_counter() - t0
        units = plan_units(Store(store_url), "hydra", SCENARIO)
        unit = units[0]
        ds = Store(store_url).open(SCENARIO)
        n_beam = int(ds.sizes["tx_config"])

        t0 = time.perf_counter()
        warm = run_unit(store_url, "hydra", unit, {}, sweep_id="warm-up")
        warm_s = time.perf_counter() - t0
        walls, cpus, algo = [], [], []
        for i in range(7):
            t = time.perf_counter()
            c = time.process_time()
            res = run_unit(store_url, "hydra", unit, {}, sweep_id=f"bench-{i}")
            cpus.append(time.process_time() - c)
            walls.append(time.perf_counter() - t)
            algo.append(res["seconds"])
        in_proc = float(np.median(walls))

        from radarflow.flows.engine import run_algorithm

        t = time.perf_counter()
        flow_res = run_algorithm(store_url, "hydra", SCENARIO, {}, sweep_id="bench-prefect")
        flow_s = time.perf_counter() - t
        t = time.perf_counter()
        run_algorithm(store_url, "hydra", SCENARIO, {}, sweep_id="bench-prefect-2")
        flow2_s = time.perf_counter() - t

    out = {
        "benchmark": "hydra_flow_13_beams",
        "scenario": SCENARIO,
        "overrides": OVERRIDES,
        "units": len(units),
        "unit": asdict(unit),
        "beams_in_store": n_beam,
        "detections": warm["detections"],
        "simulate_s": round(sim_s, 2),
        "ingest_s": round(ingest_s, 2),
        "warm_up_s": round(warm_s, 3),
        "in_process_ms_median": round(1e3 * in_proc, 1),
        "in_process_ms_best": round(1e3 * min(walls), 1),
        "in_process_cpu_ms_median": round(1e3 * float(np.median(cpus)), 1),
        "hydra_localize_ms_median": round(1e3 * float(np.median(algo)), 1),
        "store_io_ms_median": round(1e3 * (in_proc - float(np.median(algo))), 1),
        "prefect_flow_s": round(flow_s, 3),
        "prefect_overhead_s": round(flow_s - in_proc * len(flow_res), 3),
        "prefect_flow_second_call_s": round(flow2_s, 3),
        "prefect_note": "run_algorithm (validation, planning, one Prefect flow with one task per unit) in this process; "
                        "overhead = flow wall - units x in-process median; the first call includes the ephemeral "
                        "Prefect server's start-up",
        "cpu_note": "process CPU time of all threads per run_unit call",
        "load_average_1min": round(os.getloadavg()[0], 2),
        "target_s": TARGET_S,
    }
    ok = in_proc <= TARGET_S
    out["pass"] = bool(ok)
    print(json.dumps(out))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
