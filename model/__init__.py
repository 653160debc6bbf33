"""Depth completion: the network, baselines, losses, metrics, training and evaluation."""

from realdata import __version__

__all__ = ["__version__"]
