"""The old flat module names (hitscan.renderer, hitscan.rays, ...) for one release: each is
the moved module itself, under its old name too, with a DeprecationWarning."""
from __future__ import annotations

import importlib
import sys
import warnings


def alias(old: str, new: str) -> None:
    """Makes the module being imported as `old` the module `new` (same object: attributes
    set through either name are seen through both)."""
    warnings.warn(f"{old} moved to {new}; the old name goes in the next release",
                  DeprecationWarning, stacklevel=3)
    sys.modules[old] = importlib.import_module(new)
