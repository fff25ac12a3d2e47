"""Moved to hitscan.render.renderer; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.render.renderer")
