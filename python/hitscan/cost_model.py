"""Moved to hitscan.bench.cost_model; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.bench.cost_model")
