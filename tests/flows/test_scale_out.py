"""Runs on an existing dask.distributed cluster, on an fsspec object store, and two sweeps at once."""

import os
import subprocess
import sys
from pathlib import Path

import yaml
from distributed import LocalCluster

from radarflow.catalog import results as rs
from radarflow.catalog.storage import Location
from radarflow.catalog.store import Store
from radarflow.flows.runs import plan_units, run_unit
from radarflow.flows.sweeps import run_sweep

sys.path.insert(0, str(Path(__file__).parents[1] / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

RADARFLOW = str(Path(sys.executable).parent / "radarflow")


def _spec(tmp_path, name, sigmas):
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({"sweep_id": name, "algorithm": "mpl", "experiments": [{"name": "flow-uwb"}],
                                 "grid": {"product": {"sigma_i_m": sigmas}}}))
    return p


def test_sweep_on_an_existing_cluster(uwb_store, tmp_path):
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        out = run_sweep(_spec(tmp_path, "ext", [0.05]), uwb_store, scheduler=cluster.scheduler_address, progress=False)
    assert out["computed"] == 2
    _, rows = rs.query(Location.parse(uwb_store), "SELECT count(DISTINCT run_key) FROM metrics WHERE sweep_id = 'ext'")
    assert rows == [(4,)]


def test_ingest_and_run_on_an_object_store_url(tmp_path):
    url = "memory://radarflow-scale-out/store"
    s = Store(url)
    s.ingest(write_native_experiment(tmp_path / "raw", spec_uwb(n_pose=3, n_slow=80, n_bins=40), "obj-exp"))
    unit = plan_units(s, "mpl", "obj-exp")[0]
    out = run_unit(url, "mpl", unit, {}, "objstore")
    assert s.open_product("obj-exp", "mpl", out["run_keys"]["mpl"]).attrs["run_key"] == out["run_keys"]["mpl"]
    _, rows = rs.query(s.loc, "SELECT variant, count(*) FROM metrics WHERE sweep_id = 'objstore' GROUP BY 1 ORDER BY 1")
    assert [r[0] for r in rows] == ["mpl", "sigma-superposition"]


def test_two_sweeps_into_one_results_root_at_once(uwb_store, tmp_path):
    specs = [_spec(tmp_path, "left", [0.04, 0.05]), _spec(tmp_path, "right", [0.05, 0.06])]
    procs = [subprocess.Popen([RADARFLOW, "sweep", "run", str(p), "--store", uwb_store, "--json"], env=dict(os.environ),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for p in specs]
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-1500:]
    _, rows = rs.query(Location.parse(uwb_store),
                       "SELECT sweep_id, count(DISTINCT run_key), count(*) FROM metrics GROUP BY 1 ORDER BY 1")
    assert [(r[0], r[1]) for r in rows] == [("left", 8), ("right", 8)]
    # sigma 0.05 is in both sweeps: the same run (same key, SPEC's key has no sweep_id) is recorded once per sweep
    _, dup = rs.query(Location.parse(uwb_store),
                      "SELECT sweep_id, run_key, metric, target_id FROM metrics GROUP BY ALL HAVING count(*) > 1")
    assert dup == []
    _, shared = rs.query(Location.parse(uwb_store), "SELECT count(DISTINCT run_key) FROM metrics WHERE sweep_id = 'left' "
                         "AND run_key IN (SELECT run_key FROM metrics WHERE sweep_id = 'right')")
    assert shared == [(4,)]
    # each run's file is whole: it reads, and its rows all carry that run's key
    for f in (Path(uwb_store) / "results").rglob("part-*.parquet"):
        import pyarrow.parquet as pq

        keys = set(pq.read_table(f, columns=["run_key"]).column("run_key").to_pylist())
        assert keys <= {f.name[5:21]}
