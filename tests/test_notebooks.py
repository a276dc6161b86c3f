"""The notebooks run top to bottom against a real store (nbclient, a real kernel)."""

import json
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

sys.path.insert(0, str(Path(__file__).parent / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# appended to the notebook: what its summary and CDF show, for the assertions
CHECK = """import json
print('CHECK', json.dumps({'n': summary[summary.metric == 'chamfer'].groupby('variant').n.sum().to_dict(),
                           'legend': [t.get_text() for t in ax.get_legend().get_texts()],
                           'styles': sorted({(ln.get_linestyle(), ln.get_marker()) for ln in ax.get_lines()})}))"""


def _execute(name, tmp_path, **parameters) -> tuple[list, dict]:
    """Run the notebook, with ``parameters`` set after its parameters cell (as papermill's ``-p`` does)."""
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    (at,) = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
    nb.cells.insert(at + 1, nbformat.v4.new_code_cell("\n".join(f"{k} = {v!r}" for k, v in parameters.items())))
    nb.cells.append(nbformat.v4.new_code_cell(CHECK))
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    printed = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    (check,) = [ln for ln in printed.splitlines() if ln.startswith("CHECK ")]
    return outputs, json.loads(check.removeprefix("CHECK "))


@pytest.fixture
def store_with_an_earlier_code_version(tmp_path, monkeypatch):
    """Sweep ``nbtest``: its latest complete run made two settings; an earlier code version made one of them.

    The notebook pooled all of them, while ``results summary --sweep-id nbtest`` counts the latest run's only
    (outside review, 2026-12-22: 18 rows of 9 run sets in the notebook, n = 4 in the CLI)."""
    from radarflow.catalog.storage import Location
    from radarflow.catalog.store import Store
    from radarflow.catalog.version import CODE_VERSION_ENV, code_version
    from radarflow.flows.runs import plan_units, run_unit

    store = str(tmp_path / "store")
    Store(store).ingest(write_native_experiment(tmp_path / "raw", spec_uwb(n_pose=3, n_slow=80, n_bins=40), "nb-exp"))
    units = plan_units(Store(store), "mpl", "nb-exp")
    old, current = set(), set()
    with monkeypatch.context() as m:
        m.setenv(CODE_VERSION_ENV, "0.0.1+gearlier")
        code_version.cache_clear()
        for unit in units:
            old.update(run_unit(store, "mpl", unit, {}, "nbtest")["run_keys"].values())
    code_version.cache_clear()
    for unit in units:
        for params in ({}, {"explain": "none"}):  # a two-setting sweep for the parameter comparison
            current.update(run_unit(store, "mpl", unit, params, "nbtest")["run_keys"].values())
    Location.parse(store).write_json({"status": "complete", "run_keys": sorted(current)}, "results", "sweeps", "nbtest.json")
    monkeypatch.setenv("RADARFLOW_STORE", store)
    return old, current


@pytest.mark.parametrize("name", ["results.ipynb"])
def test_notebook_executes(name, tmp_path, store_with_an_earlier_code_version):
    old, current = store_with_an_earlier_code_version
    outputs, shown = _execute(name, tmp_path)
    assert any("mpl" in str(o.get("data", {}).get("text/plain", "")) for o in outputs)
    printed = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "parameters that vary within a sweep: explain" in printed
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the CDF figure is shown
    # the sweep's latest complete run only, and the note `results summary --sweep-id nbtest` prints
    assert (f"note: {len(old)} earlier runs of sweep 'nbtest' are left out because the code version changed; "
            "--all-runs includes them") in printed
    variants = sorted(shown["n"])
    assert sum(shown["n"].values()) == len(current) and len(variants) == 2  # chamfer: one row per run
    # every curve has its own line style and marker: two variants with the same values lie on one another
    assert len(shown["styles"]) == len(shown["legend"]) >= 2
    assert [t for t in shown["legend"] if "chamfer" in t] == [f"mpl/{v} (chamfer, n={len(current) // 2})" for v in variants]


def test_notebook_all_runs_pools_the_earlier_code_version(tmp_path, store_with_an_earlier_code_version):
    old, current = store_with_an_earlier_code_version
    outputs, shown = _execute("results.ipynb", tmp_path, SWEEP_ID="nbtest", ALL_RUNS=True)
    printed = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "earlier runs" not in printed and sum(shown["n"].values()) == len(old) + len(current)
