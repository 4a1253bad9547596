"""Scenes are data: TOML files layered over documented defaults, validated strictly."""

from .defaults import DEFAULTS
from .loader import defaults, gel_of, load_scene, parse_override, resolve

__all__ = ["DEFAULTS", "defaults", "gel_of", "load_scene", "parse_override", "resolve"]
