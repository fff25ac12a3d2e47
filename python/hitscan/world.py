"""Moved to hitscan.render.world; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.render.world")
