"""The optional dependencies: the core needs numpy alone; each of the others comes with an
extra of the package (pyproject.toml), and a feature that needs a missing one says which."""
from __future__ import annotations

import importlib
from types import ModuleType

#: module -> (pip package, the extra that brings it)
OPTIONAL = {"trimesh": ("trimesh", "mesh"), "PIL": ("pillow", "render"),
            "matplotlib": ("matplotlib", "plot"), "tqdm": ("tqdm", "bench"),
            "tomli": ("tomli", "render"), "dask": ("dask[distributed]", "distributed"),
            "distributed": ("dask[distributed]", "distributed")}


def require(module: str, feature: str) -> ModuleType:
    """The optional module, or ModuleNotFoundError naming the feature, the package and the
    extra to install: `require("trimesh", "load() of mesh files")`."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        package, extra = OPTIONAL[module.split(".")[0]]
        raise ModuleNotFoundError(
            f"{feature} needs {package}, which is not installed: pip install 'hitscan[{extra}]' "
            f"(or 'hitscan[all]', or {package} alone)", name=module) from exc
