"""Building a SceneSpec in bpy: a factory scene, its device, the table and parts, lights, and
one camera per view (the only place OpenCV and Blender camera axes meet)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from realdata.camera import Intrinsics, look_at
from synth._bpy import import_bpy
from synth.blender.config import (
    CLIP_END,
    CLIP_START,
    CV_TO_BLENDER,
    GPU_BACKENDS,
    PLAIN,
    SENSOR_WIDTH_MM,
    BlenderConfig,
)
from synth.blender.materials import make_material, set_world
from synth.parts import build_mesh
from synth.scenes import (
    LightSpec,
    MaterialSpec,
    SceneSpec,
    TextureSpec,
    ViewSpec,
)


def build_scene(spec: SceneSpec, cfg: BlenderConfig):
    """Reset Blender and build the spec's table, parts, lights and world; returns the scene.

    No camera yet: :func:`set_camera` adds one per view.
    """
    bpy = import_bpy()
    scene = new_scene(bpy, cfg)

    materials: dict[tuple[MaterialSpec, TextureSpec], object] = {}

    def material(m: MaterialSpec, texture: TextureSpec = PLAIN):
        if (m, texture) not in materials:
            materials[m, texture] = make_material(bpy, m, texture)
        return materials[m, texture]

    table_material = material(spec.table.material, spec.table.texture)
    for name, size, centre in spec.static_boxes():  # the table, and floor and walls if any
        box = trimesh.creation.box(size)
        box.apply_translation(centre)
        add_mesh(bpy, scene, name, box, np.eye(4), table_material, 0)
    for obj in spec.objects:
        mesh = build_mesh(obj.mesh)
        add_mesh(
            bpy,
            scene,
            f"object_{obj.instance_id:04d}",
            mesh,
            np.array(obj.T_world_obj, np.float64),
            material(obj.material),
            obj.instance_id,
        )
    for k, light in enumerate(spec.lights):
        add_light(bpy, scene, f"light_{k:02d}", light)
    set_world(bpy, scene, spec.ambient, spec.environment)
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


def new_scene(bpy, cfg: BlenderConfig):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    set_device(bpy, scene, cfg.device)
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


def set_device(bpy, scene, device: str) -> None:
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


def add_mesh(bpy, scene, name: str, mesh: trimesh.Trimesh, T_world_obj, mat, pass_index: int):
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


def add_light(bpy, scene, name: str, light: LightSpec) -> None:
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
