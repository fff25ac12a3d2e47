"""Moved to hitscan.render.rays; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.render.rays")
