"""The notebooks run top to bottom against a real store (nbclient, a real kernel)."""

import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

sys.path.insert(0, str(Path(__file__).parent / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["results.ipynb"])
def test_notebook_executes(name, tmp_path, monkeypatch):
    from radarflow.catalog.store import Store
    from radarflow.flows.runs import plan_units, run_unit

    store = str(tmp_path / "store")
    Store(store).ingest(write_native_experiment(tmp_path / "raw", spec_uwb(n_pose=3, n_slow=80, n_bins=40), "nb-exp"))
    for unit in plan_units(Store(store), "mpl", "nb-exp"):
        for params in ({}, {"explain": "none"}):  # a two-setting sweep for the parameter comparison
            run_unit(store, "mpl", unit, params, "nbtest")
    monkeypatch.setenv("RADARFLOW_STORE", store)
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any("mpl" in str(o.get("data", {}).get("text/plain", "")) for o in outputs)
    assert any("parameters that vary within a sweep: explain" in o.get("text", "") for o in outputs)
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the CDF figure is shown
