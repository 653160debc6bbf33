"""Blender (Cycles) backend: RGB, true depth, normals and instance ids of a SceneSpec.

Materials are principled BSDFs with the spec's colour, metallic, roughness, anisotropy
(Blender's default tangent: circles about the mesh's own z axis) and clear coat; a table
texture is a small procedural node graph (noise, checker, voronoi) over the table's object
coordinates that mixes two colours; the world is a uniform white light of strength
``ambient`` plus, when ``environment.hdri`` is set, an equirectangular HDRI (one of the
studio HDRIs shipped in bpy's ``datafiles/studiolights/world``, or a path) turned about z.
Every parameter comes from the spec; a neutral value (anisotropy 0, coat 0, texture
``none``, no HDRI) leaves Blender's node graph exactly as without the feature.

Each view is rendered by Cycles into a multilayer EXR in a work folder (in background mode
Blender's Render Result holds no pixels), read back with the ``OpenEXR`` package and
converted to the project's conventions (DESIGN.md): depth is z along the optical axis in
metres, normals are unit vectors in the camera frame with OpenCV axes, RGB is sRGB uint8.
This module is the only place where OpenCV and Blender camera axes meet.

Depth and Object Index are those of each pixel's first sample, which Cycles always shoots
through the pixel centre: they are exact and never blended, whatever the pixel filter. The
Normal pass is the filter-weighted mean over all samples, so within about a filter radius of
an edge it mixes the normals of both sides; ``BlenderConfig.filter_width=0.01`` makes every
sample go through the centre (exact normals everywhere) at the price of a point-sampled,
aliased RGB image.

bpy is one scene per process and not thread-safe: call :func:`render_scene` from one thread;
every call starts from an empty factory scene, so it can be called repeatedly.

Modules: :mod:`~synth.blender.config`, :mod:`~synth.blender.scene` (the scene in bpy),
:mod:`~synth.blender.materials`, :mod:`~synth.blender.passes` (render, read back).
"""

from synth.blender.config import (
    CLIP_END,
    CLIP_START,
    CV_TO_BLENDER,
    GPU_BACKENDS,
    HDRI_MAP_RESOLUTION,
    PLAIN,
    SENSOR_WIDTH_MM,
    BlenderConfig,
    ViewPasses,
)
from synth.blender.materials import hdri_path, studio_hdri_dir
from synth.blender.passes import linear_to_srgb8, render_scene, render_still
from synth.blender.scene import build_scene, camera_params, set_camera

__all__ = [
    "BlenderConfig",
    "CLIP_END",
    "CLIP_START",
    "CV_TO_BLENDER",
    "GPU_BACKENDS",
    "HDRI_MAP_RESOLUTION",
    "PLAIN",
    "SENSOR_WIDTH_MM",
    "ViewPasses",
    "build_scene",
    "camera_params",
    "hdri_path",
    "linear_to_srgb8",
    "render_scene",
    "render_still",
    "set_camera",
    "studio_hdri_dir",
]
