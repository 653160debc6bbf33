"""The project's one guarded import of ``bpy`` (Blender as a Python module).

Modules that render import bpy through :func:`import_bpy` inside the functions that need it,
so that importing them (and everything else in the project) works without Blender.
"""

from __future__ import annotations

from types import ModuleType


def import_bpy() -> ModuleType:
    """Import and return ``bpy``; raise an ImportError that says how to install it."""
    try:
        import bpy
    except ImportError as e:
        raise ImportError(
            "bpy (Blender as a Python module) is needed for rendering: pip install bpy==5.0.1 "
            "(needs Python 3.11; see ../shared/DEPENDENCIES.md)"
        ) from e
    return bpy
