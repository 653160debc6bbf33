"""The project's one guarded import of ``bpy`` (Blender as a Python module).

Modules that render import bpy through :func:`import_bpy` inside the functions that need it,
so that importing them (and everything else in the project) works without Blender.
"""

from __future__ import annotations

import re
import sys
from types import ModuleType

# Importing bpy puts Blender's script folders (bpy/<version>/scripts/...) on sys.path; a
# spawned worker inherits the parent's sys.path, where scripts/modules/bpy (pure Python) would
# shadow the real module and fail with "No module named '_bpy'".
_BLENDER_SCRIPTS = re.compile(r"[/\\]bpy[/\\]\d+\.\d+[/\\]scripts")


def import_bpy() -> ModuleType:
    """Import and return ``bpy``; raise an ImportError that says how to install it."""
    if "bpy" not in sys.modules:
        sys.path[:] = [p for p in sys.path if not _BLENDER_SCRIPTS.search(p)]
    try:
        import bpy
    except ImportError as e:
        raise ImportError(
            "bpy (Blender as a Python module) is needed for rendering: pip install bpy==5.0.1 "
            f"(needs Python 3.11; see ../shared/DEPENDENCIES.md); the import failed with: {e}"
        ) from e
    return bpy
