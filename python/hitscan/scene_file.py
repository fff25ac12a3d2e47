"""Moved to hitscan.render.scene_file; this name works until the next release."""
from ._moved import alias

alias(__name__, "hitscan.render.scene_file")
