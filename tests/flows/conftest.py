import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402


@pytest.fixture
def uwb_store(tmp_path):
    """A store holding a small UWB experiment (3 positions, 2 trials) for running MPL."""
    from radarflow.catalog.store import Store

    root = str(tmp_path / "store")
    m = write_native_experiment(tmp_path / "raw", spec_uwb(n_pose=3, n_slow=120, n_bins=50), "flow-uwb")
    Store(root).ingest(m)
    return root
