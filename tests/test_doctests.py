"""Run every module's docstring examples, imported by package name (radarflow.*).

(pytest's --doctest-modules would import ``ops/x.py`` as ``ops.x``, which poisons
numba's on-disk cache with a module name that does not exist when installed.)
"""

import doctest
import importlib
import pkgutil

import pytest

import radarflow.catalog
import radarflow.cli
import radarflow.flows
import radarflow.ops
import radarflow.schemas

PACKAGES = [radarflow.schemas, radarflow.ops, radarflow.catalog, radarflow.flows, radarflow.cli]
MODULES = sorted(
    m.name for pkg in PACKAGES for m in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + ".") if not m.ispkg
)


@pytest.mark.parametrize("name", sorted(set(MODULES)))
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} doctest examples failed"
