"""Synthetic scenes: sampling, Blender rendering and artifact models."""

from realdata import __version__

__all__ = ["__version__"]
