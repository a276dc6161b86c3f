"""radarflow.schemas: SPEC sections 1-4 as plain Python data.

Names of dims, variables, attrs, element tables, the manifest model and the
results tables are spelled once, here, and imported everywhere else.  This
package imports nothing else of radarflow's.
"""

from __future__ import annotations

from radarflow.schemas.conventions import (
    RADAR_MODELS,
    C,
    ElementTable,
    element_table,
)
from radarflow.schemas.datasets import (
    FMCW,
    UWB,
    DatasetSchema,
    SchemaError,
    build_fmcw,
    build_uwb,
    validate,
)

__all__ = [
    "C",
    "FMCW",
    "RADAR_MODELS",
    "UWB",
    "DatasetSchema",
    "ElementTable",
    "SchemaError",
    "build_fmcw",
    "build_uwb",
    "element_table",
    "validate",
]
