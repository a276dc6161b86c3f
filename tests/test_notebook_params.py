"""notebooks/results.ipynb on a store whose sweep holds Hydra and MPL runs: the parameter comparison keeps both."""

import json
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from radarflow.catalog import results as rs
from radarflow.catalog.storage import Location

ROOT = Path(__file__).resolve().parents[1]


def _write(loc, key, alg, variant, metric, params, value):
    row = {"experiment": "e", "trial": "t0", "algorithm": alg, "variant": variant, "metric": metric, "value": value,
           "unit": "m", "target_id": "h1", "run_key": key, "sweep_id": "grid", "params_json": json.dumps(params),
           "code_version": "x", "data_version": "d"}
    rs.write_part(loc, "metrics", [row], sweep_id="grid", algorithm=alg, run_key=key)


def test_parameter_comparison_with_hydra_and_mpl_in_one_store(tmp_path, monkeypatch):
    loc = Location.parse(str(tmp_path / "store"))
    for i, cap in enumerate((3, 6)):  # Hydra varies `cap`, MPL varies `explain`: each lacks the other's parameter
        _write(loc, f"{i}" * 16, "hydra", "single-bounce", "localization_error", {"cap": cap, "method": "fast"}, 0.1 * (i + 1))
    for i, explain in enumerate(("full", "none")):
        _write(loc, f"{i + 5}" * 16, "mpl", "mpl", "chamfer", {"explain": explain, "sigma_i_m": 0.05}, 0.3 + i)
    monkeypatch.setenv("RADARFLOW_STORE", str(tmp_path / "store"))
    nb = nbformat.read(ROOT / "notebooks" / "results.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    (cell,) = [c for c in nb.cells if c.cell_type == "code" and "by_setting" in c.source]
    assert not [o for o in cell.outputs if o.output_type == "error"]
    printed = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")
    assert "parameters that vary within a sweep: cap, explain" in printed
    (table,) = [o.data["text/plain"] for o in cell.outputs if o.output_type == "execute_result"]
    lines = table.splitlines()[1:]
    assert "Empty DataFrame" not in table and len(lines) == 4
    assert sorted(" ".join(ln.split()[1:6]) for ln in lines) == [
        "grid hydra single-bounce 3 -", "grid hydra single-bounce 6 -", "grid mpl mpl - full", "grid mpl mpl - none"]
