"""hitscan.radiometry: energy transfer between surfaces from the core's visibility queries.
`viewfactor` (view factors between groups of triangles: Monte Carlo and quadrature, with
their standard errors), `viewfactor_cases` (analytic cases they are checked against) and
`radiosity` (the radiosity system solved from them). numpy only.

    F, stderr = hitscan.radiometry.view_factors(mesh, groups)
    b = hitscan.radiometry.solve_radiosity(F, emission, reflectance).radiosity
"""
from __future__ import annotations

from .radiosity import solve_radiosity
from .viewfactor import view_factors

__all__ = ["solve_radiosity", "view_factors"]
