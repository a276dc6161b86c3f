"""radarflow.ops: pure numerical functions over numpy/xarray (no I/O, no Prefect)."""
