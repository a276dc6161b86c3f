"""radarflow.catalog: the store (zarr experiments, ledger, results) and raw formats."""
