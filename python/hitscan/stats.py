"""Moved to hitscan.bench.stats; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.bench.stats")
