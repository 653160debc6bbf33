"""Real data and the frame format: camera conventions, frames, configs."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("metaldepth")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
