"""docs/native.md lists every variable of each dataset schema with its dims, dtype and units string."""

from pathlib import Path

import pytest

from radarflow.schemas import datasets as d

DOC = Path(__file__).resolve().parents[2] / "docs" / "native.md"
KIND = {"UOT": "str", "i": "int", "f": "float", "b": "bool", "c": "complex"}


def _rows(schema):
    extra = d.FMCW_OPTIONAL if schema is d.FMCW else {}
    for name, v in [*schema.all_vars.items(), *((f"{n}` (optional", v) for n, v in extra.items())]:
        yield f"| `{name}` | {', '.join(v.dims)} | {v.dtype or KIND[v.kind]} | `{v.units}` |".replace("` (optional`", "` (optional)")


@pytest.mark.parametrize("schema", [d.FMCW, d.UWB], ids=lambda s: s.name)
def test_the_native_format_page_lists_every_variable(schema):
    text = DOC.read_text()
    missing = [r for r in _rows(schema) if r not in text]
    assert not missing, missing
    for attr in schema.required_attrs:
        assert f"`{attr}`" in text
