"""Moved to hitscan.radiometry.viewfactor_cases; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.radiometry.viewfactor_cases")
