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
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenEXR
import trimesh

from realdata.camera import Intrinsics, look_at, pixel_rays
from synth._bpy import import_bpy
from synth.parts import build_mesh
from synth.scenes import (
    EnvironmentSpec,
    LightSpec,
    MaterialSpec,
    SceneSpec,
    TextureSpec,
    ViewSpec,
)

# Camera near and far clip planes, metres.
CLIP_START = 0.05
CLIP_END = 20.0
# Any sensor width works (the focal length follows from it); 36 mm is Blender's default.
SENSOR_WIDTH_MM = 36.0
# OpenCV camera axes (x right, y down, z forward) -> Blender's (x right, y up, looks down -z).
CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])
GPU_BACKENDS = ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")
PLAIN = TextureSpec()
# Resolution of the world's importance-sampling map when an HDRI lights the scene.
HDRI_MAP_RESOLUTION = 512


@dataclass(frozen=True)
class BlenderConfig:
    """How Cycles renders (not what: that is all in the SceneSpec; nothing here is random).

    Attributes:
        samples: Cycles samples per pixel.
        denoise: run OpenImageDenoise on the RGB image (not on the geometry passes).
        device: ``"CPU"`` or ``"GPU"``; GPU tries OptiX, CUDA, HIP, Metal, oneAPI in that order
            and raises if none has a device.
        threads: CPU render threads, 0 = all cores.
        max_bounces: Cycles' total light path bounces.
        filter_width: pixel filter (Blackman-Harris) width in pixels, Blender's default 1.5
            anti-aliases RGB; 0.01 (the smallest) sends every sample through the pixel centre,
            which only changes RGB (aliased) and normals near edges (exact instead of
            blended). Depth and instance ids are of the centre ray either way.
    """

    samples: int = 16
    denoise: bool = True
    device: str = "CPU"
    threads: int = 0
    max_bounces: int = 4
    filter_width: float = 1.5


@dataclass
class ViewPasses:
    """What one view's render gives, all (H, W) of the view's intrinsics.

    Attributes:
        rgb: (H, W, 3) uint8 sRGB.
        depth: (H, W) float32 metres, z along the optical axis; 0 where no surface was hit.
        normals: (H, W, 3) float32 unit surface normals in the camera frame (OpenCV axes: x
            right, y down, z forward), turned to face the camera (n . view ray < 0); zeros where
            no surface was hit.
        instance: (H, W) uint16 ``ObjectSpec.instance_id`` of the surface at each pixel, 0 for
            the table and the background.
    """

    rgb: np.ndarray
    depth: np.ndarray
    normals: np.ndarray
    instance: np.ndarray


def render_scene(spec: SceneSpec, cfg: BlenderConfig, workdir: Path) -> dict[str, ViewPasses]:
    """Render every view of ``spec``; returns view name -> passes.

    The per-view EXR files are written to ``workdir`` (created if missing) and left there.
    """
    with _quiet_stdout():
        return _render_scene(spec, cfg, workdir)


def _render_scene(spec: SceneSpec, cfg: BlenderConfig, workdir: Path) -> dict[str, ViewPasses]:
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    scene = build_scene(spec, cfg)
    out = {}
    for view in spec.views:
        path = workdir / f"{view.name}.exr"
        set_camera(scene, view, path)
        render_still(scene, path)
        out[view.name] = _read_passes(path, view)
    return out


def build_scene(spec: SceneSpec, cfg: BlenderConfig):
    """Reset Blender and build the spec's table, parts, lights and world; returns the scene.

    No camera yet: :func:`set_camera` adds one per view.
    """
    bpy = import_bpy()
    scene = _new_scene(bpy, cfg)

    materials: dict[tuple[MaterialSpec, TextureSpec], object] = {}

    def material(m: MaterialSpec, texture: TextureSpec = PLAIN):
        if (m, texture) not in materials:
            materials[m, texture] = _material(bpy, m, texture)
        return materials[m, texture]

    table = trimesh.creation.box((spec.table.size[0], spec.table.size[1], spec.table.thickness))
    table.apply_translation((0.0, 0.0, -spec.table.thickness / 2))
    table_material = material(spec.table.material, spec.table.texture)
    _add_mesh(bpy, scene, "table", table, np.eye(4), table_material, 0)
    for obj in spec.objects:
        mesh = build_mesh(obj.mesh)
        _add_mesh(
            bpy,
            scene,
            f"object_{obj.instance_id:04d}",
            mesh,
            np.array(obj.T_world_obj, np.float64),
            material(obj.material),
            obj.instance_id,
        )
    for k, light in enumerate(spec.lights):
        _add_light(bpy, scene, f"light_{k:02d}", light)
    _set_world(bpy, scene, spec.ambient, spec.environment)
    return scene


def camera_params(intr: Intrinsics) -> dict[str, float]:
    """Blender camera and render settings that give exactly the pinhole ``intr``.

    With a horizontal sensor fit, Blender's image plane spans the sensor width over the
    ``width`` pixels, pixel ``i``'s centre is ``i + 0.5`` pixels from the left edge, and the
    optical axis is at the image centre moved by ``shift * width`` pixels (both axes; a pixel
    is ``pixel_aspect_y / pixel_aspect_x`` times as tall as it is wide).
    """
    w, h = intr.width, intr.height
    # Blender wants pixel aspects >= 1: the larger of the two carries the ratio.
    if intr.fy >= intr.fx:
        aspect_x, aspect_y = intr.fy / intr.fx, 1.0
    else:
        aspect_x, aspect_y = 1.0, intr.fx / intr.fy
    return {
        "sensor_width": SENSOR_WIDTH_MM,
        "lens": intr.fx * SENSOR_WIDTH_MM / w,
        # OpenCV's cx is a pixel index (centre of pixel 0 at 0): the image centre is (w-1)/2.
        "shift_x": ((w - 1) / 2 - intr.cx) / w,
        # Blender's y is up, rows go down; a row is fx/fy pixel widths tall.
        "shift_y": (intr.cy - (h - 1) / 2) * (intr.fx / intr.fy) / w,
        "pixel_aspect_x": aspect_x,
        "pixel_aspect_y": aspect_y,
    }


def linear_to_srgb8(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) linear RGB -> uint8 sRGB (IEC 61966-2-1 transfer function, clipped to [0, 1])."""
    c = np.clip(np.nan_to_num(rgb.astype(np.float64), nan=0.0), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def _new_scene(bpy, cfg: BlenderConfig):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    _set_device(bpy, scene, cfg.device)
    scene.cycles.samples = cfg.samples
    scene.cycles.use_denoising = cfg.denoise
    scene.cycles.denoiser = "OPENIMAGEDENOISE"
    scene.cycles.max_bounces = cfg.max_bounces
    # Not BOX: Cycles ignores filter_width for the box filter (always 1 pixel).
    scene.cycles.pixel_filter_type = "BLACKMAN_HARRIS"
    scene.cycles.filter_width = cfg.filter_width
    if cfg.threads > 0:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = cfg.threads
    else:
        scene.render.threads_mode = "AUTO"
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.use_compositing = False
    scene.render.use_sequencer = False
    layer = scene.view_layers[0]
    layer.use_pass_combined = True
    layer.use_pass_z = True
    layer.use_pass_normal = True
    layer.use_pass_object_index = True
    image = scene.render.image_settings
    image.media_type = "MULTI_LAYER_IMAGE"
    image.file_format = "OPEN_EXR_MULTILAYER"
    image.color_depth = "32"  # half floats would round depth to ~0.5 mm at 1 m
    image.exr_codec = "ZIP"
    image.use_exr_interleave = True
    return scene


def _set_device(bpy, scene, device: str) -> None:
    if device == "CPU":
        scene.cycles.device = "CPU"
        return
    if device != "GPU":
        raise ValueError(f"BlenderConfig.device must be 'CPU' or 'GPU', got {device!r}")
    prefs = bpy.context.preferences.addons["cycles"].preferences
    available = [t[0] for t in prefs.get_device_types(bpy.context)]
    for backend in GPU_BACKENDS:
        if backend not in available:
            continue
        prefs.compute_device_type = backend
        prefs.refresh_devices()
        gpus = [d for d in prefs.get_devices_for_type(backend) if d.type == backend]
        if gpus:
            for d in prefs.devices:
                d.use = d.type == backend
            scene.cycles.device = "GPU"
            return
    raise RuntimeError(
        f"BlenderConfig.device='GPU' but Cycles found no GPU device (tried "
        f"{', '.join(GPU_BACKENDS)}; backends built into this bpy: {', '.join(available)}); "
        "use device='CPU'"
    )


def studio_hdri_dir() -> Path:
    """The folder of the CC0 studio HDRIs that ship inside the bpy wheel."""
    bpy = import_bpy()
    found = bpy.utils.system_resource("DATAFILES", path="studiolights/world")
    if not found:
        raise FileNotFoundError("bpy has no datafiles/studiolights/world folder")
    return Path(found)


def hdri_path(name: str) -> Path:
    """The image file of ``EnvironmentSpec.hdri``: a studio HDRI's file name, or a path."""
    p = Path(name)
    if len(p.parts) == 1 and not p.is_absolute():
        folder = studio_hdri_dir()
        if (folder / name).is_file():
            return folder / name
        known = sorted(q.name for q in folder.glob("*.exr"))
        raise FileNotFoundError(f"HDRI {name!r} is not a bpy studio HDRI (known: {known})")
    if not p.is_file():
        raise FileNotFoundError(f"HDRI {name!r}: no such file")
    return p


def _material(bpy, m: MaterialSpec, texture: TextureSpec):
    mat = bpy.data.materials.new(m.name)
    # New materials in bpy 5.0 come with a Principled BSDF node tree (use_nodes is deprecated).
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (*m.base_color, 1.0)
    bsdf.inputs["Metallic"].default_value = m.metallic
    bsdf.inputs["Roughness"].default_value = m.roughness
    # Only non-neutral values touch the node: anisotropy 0 / coat 0 is Blender's default BSDF.
    if m.anisotropy > 0:
        # The Tangent input stays unlinked: Cycles then uses a radial tangent about the
        # object's z (generated coordinates), which needs no UV map.
        bsdf.inputs["Anisotropic"].default_value = m.anisotropy
        bsdf.inputs["Anisotropic Rotation"].default_value = m.anisotropic_rotation
    if m.coat > 0:
        bsdf.inputs["Coat Weight"].default_value = m.coat
        bsdf.inputs["Coat Roughness"].default_value = m.coat_roughness
    if texture.kind != "none":
        color = _texture_color(mat.node_tree, texture, m.base_color)
        mat.node_tree.links.new(color, bsdf.inputs["Base Color"])
    return mat


def _socket(sockets, identifier: str):
    """A node socket by identifier (the Mix node has several sockets of each name)."""
    return next(s for s in sockets if s.identifier == identifier)


def _texture_color(tree, tex: TextureSpec, base_color):
    """Output socket of a colour mixing ``base_color`` and ``tex.color2`` by the pattern."""
    nodes, links = tree.nodes, tree.links
    coord = nodes.new("ShaderNodeTexCoord")  # Object: the table's own frame, metres
    turn = nodes.new("ShaderNodeMapping")
    turn.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(tex.rotation_deg))
    links.new(coord.outputs["Object"], turn.inputs["Vector"])
    scale = nodes.new("ShaderNodeMapping")  # p * scale + location, after the turn
    s = tex.scale
    links.new(turn.outputs["Vector"], scale.inputs["Vector"])
    # The seed moves the checker by a fraction of a period; z = 0.5 keeps the top face
    # (object z = 0) inside one layer of checker cells.
    frac = (tex.seed % 1.0, (tex.seed * 0.6180339887) % 1.0, 0.5)
    if tex.kind == "checker":
        scale.inputs["Scale"].default_value = (s, s, s)
        scale.inputs["Location"].default_value = frac
        pattern = nodes.new("ShaderNodeTexChecker")
        pattern.inputs["Scale"].default_value = 1.0
        factor = pattern.outputs["Factor"]
    elif tex.kind == "voronoi":
        scale.inputs["Scale"].default_value = (s, s, s)
        pattern = nodes.new("ShaderNodeTexVoronoi")
        pattern.voronoi_dimensions = "4D"
        pattern.inputs["W"].default_value = tex.seed
        pattern.inputs["Scale"].default_value = 1.0
        factor = pattern.outputs["Distance"]
    elif tex.kind in ("noise", "brushed"):
        # brushed: streaks along x, 40 times longer than wide.
        sx = s / 40.0 if tex.kind == "brushed" else s
        scale.inputs["Scale"].default_value = (sx, s, s)
        pattern = nodes.new("ShaderNodeTexNoise")
        pattern.noise_dimensions = "4D"
        pattern.inputs["W"].default_value = tex.seed
        pattern.inputs["Scale"].default_value = 1.0
        pattern.inputs["Detail"].default_value = 6.0 if tex.kind == "brushed" else 3.0
        stretch = nodes.new("ShaderNodeMapRange")  # noise clusters about 0.5: widen it
        stretch.clamp = True
        stretch.inputs["From Min"].default_value = 0.3
        stretch.inputs["From Max"].default_value = 0.7
        links.new(pattern.outputs["Factor"], stretch.inputs["Value"])
        factor = stretch.outputs["Result"]
    else:
        raise ValueError(f"unknown texture kind {tex.kind!r}")
    links.new(scale.outputs["Vector"], pattern.inputs["Vector"])
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.clamp_factor = True
    _socket(mix.inputs, "A_Color").default_value = (*base_color, 1.0)
    _socket(mix.inputs, "B_Color").default_value = (*tex.color2, 1.0)
    links.new(factor, _socket(mix.inputs, "Factor_Float"))
    return _socket(mix.outputs, "Result_Color")


def _add_mesh(bpy, scene, name: str, mesh: trimesh.Trimesh, T_world_obj, mat, pass_index: int):
    from mathutils import Matrix

    data = bpy.data.meshes.new(name)
    data.from_pydata(mesh.vertices.tolist(), [], mesh.faces.tolist())
    data.validate()
    data.materials.append(mat)
    obj = bpy.data.objects.new(name, data)
    obj.matrix_world = Matrix(np.asarray(T_world_obj, np.float64).tolist())
    obj.pass_index = pass_index
    scene.collection.objects.link(obj)
    return obj


def _add_light(bpy, scene, name: str, light: LightSpec) -> None:
    from mathutils import Matrix

    data = bpy.data.lights.new(name, "AREA")
    data.shape = "SQUARE"
    data.size = light.size
    data.energy = light.power
    obj = bpy.data.objects.new(name, data)
    # An area light emits along its -z, as a Blender camera looks: reuse the camera conversion.
    T = look_at(np.array(light.position), np.array(light.target)) @ CV_TO_BLENDER
    obj.matrix_world = Matrix(T.tolist())
    scene.collection.objects.link(obj)


def _set_world(bpy, scene, ambient: float, env: EnvironmentSpec) -> None:
    world = bpy.data.worlds.new("world")
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = next(n for n in nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = ambient
    if env.hdri:
        output = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputWorld")
        coord = nodes.new("ShaderNodeTexCoord")  # Generated: the world direction
        turn = nodes.new("ShaderNodeMapping")
        # Looking the image up in directions turned by -a turns the HDRI by +a about z.
        turn.inputs["Rotation"].default_value = (0.0, 0.0, -math.radians(env.rotation_deg))
        image = nodes.new("ShaderNodeTexEnvironment")
        image.image = bpy.data.images.load(str(hdri_path(env.hdri)), check_existing=True)
        hdri = nodes.new("ShaderNodeBackground")
        hdri.inputs["Strength"].default_value = env.strength
        links.new(coord.outputs["Generated"], turn.inputs["Vector"])
        links.new(turn.outputs["Vector"], image.inputs["Vector"])
        links.new(image.outputs["Color"], hdri.inputs["Color"])
        # Blender's automatic importance map (1024 wide for these images) costs about 1-3 s
        # a render on 2 CPU cores; 512 gives the same image (mean within 0.3%) in ~0.05 s.
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = HDRI_MAP_RESOLUTION
        if ambient > 0:
            add = nodes.new("ShaderNodeAddShader")
            links.new(background.outputs["Background"], add.inputs[0])
            links.new(hdri.outputs["Background"], add.inputs[1])
            links.new(add.outputs["Shader"], output.inputs["Surface"])
        else:
            links.new(hdri.outputs["Background"], output.inputs["Surface"])
    scene.world = world


@contextlib.contextmanager
def _quiet_stdout():
    """Silence Blender's progress lines and warnings on fd 1 (our CLIs print results there)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def set_camera(scene, view: ViewSpec, path: Path) -> None:
    """Make ``view`` the scene's camera, its resolution and ``path`` its output file."""
    bpy = import_bpy()
    from mathutils import Matrix

    intr = view.intrinsics
    p = camera_params(intr)
    data = bpy.data.cameras.new(view.name)
    data.type = "PERSP"
    data.lens_unit = "MILLIMETERS"
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = p["sensor_width"]
    data.lens = p["lens"]
    data.shift_x = p["shift_x"]
    data.shift_y = p["shift_y"]
    data.clip_start = CLIP_START
    data.clip_end = CLIP_END
    cam = bpy.data.objects.new(view.name, data)
    cam.matrix_world = Matrix((np.array(view.T_world_cam, np.float64) @ CV_TO_BLENDER).tolist())
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = intr.width
    scene.render.resolution_y = intr.height
    scene.render.pixel_aspect_x = p["pixel_aspect_x"]
    scene.render.pixel_aspect_y = p["pixel_aspect_y"]
    scene.render.filepath = str(path)


def render_still(scene, path: Path) -> None:
    """Render the scene's camera into ``path`` (multilayer EXR, every enabled pass)."""
    bpy = import_bpy()
    path.unlink(missing_ok=True)
    bpy.ops.render.render(write_still=True, scene=scene.name)
    if not path.is_file():
        raise RuntimeError(f"Blender rendered {scene.camera.name} but wrote no {path}")


def _read_exr(path: Path) -> dict[str, np.ndarray]:
    """Multilayer EXR -> {"Pass.C": (H, W) float32}, without the view-layer prefix."""
    channels = {}
    with OpenEXR.File(str(path)) as f:
        for part in f.parts:
            for name, ch in part.channels.items():
                a = np.asarray(ch.pixels, dtype=np.float32)
                name = name.split(".", 1)[1] if "." in name else name
                if a.ndim == 3:  # OpenEXR groups RGB(A) channels into one array
                    for k, c in enumerate("RGBA"[: a.shape[2]]):
                        channels[f"{name}.{c}"] = a[..., k]
                else:
                    channels[name] = a
    return channels


def _read_passes(path: Path, view: ViewSpec) -> ViewPasses:
    intr = view.intrinsics
    ch = _read_exr(path)
    try:
        rgb = np.stack([ch["Combined.R"], ch["Combined.G"], ch["Combined.B"]], -1)
        z = ch["Depth.Z"]
        n_world = np.stack([ch["Normal.X"], ch["Normal.Y"], ch["Normal.Z"]], -1)
        index = ch["Object Index.X"]
    except KeyError as e:
        raise RuntimeError(f"{path}: pass {e} missing (has {sorted(ch)})") from None
    if z.shape != (intr.height, intr.width):
        raise RuntimeError(f"{path}: image is {z.shape}, expected {intr.height}x{intr.width}")

    # Where nothing is hit, Cycles writes a huge depth (1e10).
    hit = np.isfinite(z) & (z > 0) & (z <= CLIP_END)
    depth = np.where(hit, z, 0).astype(np.float32)

    R_world_cam = np.array(view.T_world_cam, np.float64)[:3, :3]
    n = n_world.astype(np.float64) @ R_world_cam  # row-vector form of R_world_cam^T @ n
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(hit[..., None], n / np.maximum(length, 1e-12), 0.0)
    facing_away = np.einsum("hwc,hwc->hw", n, pixel_rays(intr)) > 0
    n[facing_away] *= -1

    instance = np.where(hit, np.round(index), 0).astype(np.uint16)
    return ViewPasses(
        rgb=linear_to_srgb8(rgb),
        depth=depth,
        normals=n.astype(np.float32),
        instance=instance,
    )
