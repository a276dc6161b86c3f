"""Raw capture formats: readers (manifest ``format:`` names) and writers.

``READERS`` maps a manifest format name to its reader class; see
:mod:`radarflow.catalog.formats.base` for the contract.
"""

from __future__ import annotations

from radarflow.catalog.formats.base import FmcwPart, FormatError, Reader, UwbPart

READERS: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: make ``cls`` the reader of ``cls.format``."""
    READERS[cls.format] = cls
    return cls


def reader_for(fmt: str) -> type:
    _load_all()
    try:
        return READERS[fmt]
    except KeyError:
        raise FormatError(f"no reader for format {fmt!r}; available: {', '.join(sorted(READERS))}") from None


def _load_all() -> None:
    import importlib
    import pkgutil

    for mod in pkgutil.iter_modules(__path__):
        if mod.name not in ("base",):
            importlib.import_module(f"{__name__}.{mod.name}")


__all__ = ["READERS", "FmcwPart", "FormatError", "Reader", "UwbPart", "reader_for", "register"]
