"""The IR pair of a SceneSpec, rendered in Mitsuba 3 under the camera's dot projector.

The scene's meshes (the table box and every part, the same ``trimesh`` meshes Blender gets)
are written once per scene as PLY files and loaded into one Mitsuba scene; each view then
only moves the two IR sensors and the projector. Mitsuba's camera frame has x left and y up:
``T_world_mitsuba = T_world_cv @ diag(-1, -1, 1, 1)``, here and nowhere else.

Materials in the near infrared (about 850 nm), from each :class:`MaterialSpec`:

- metal (``metallic`` 1): a conductor with the complex IOR of the preset's metal at 850 nm
  (:data:`METAL_IOR_850NM`, via :data:`PRESET_METAL`), smooth below ``alpha`` 1e-3, else a
  rough (GGX) conductor with ``alpha = roughness^2`` (the principled-BSDF mapping);
- dielectric (``metallic`` 0): a rough plastic (diffuse base under a dielectric interface,
  IOR 1.5) with an IR albedo from the visible colour (see :class:`IRMaterialConfig`), or
  Lambertian at roughness >= ``lambertian_roughness``;
- in between (metallic paint): a blend of the two, weighted by ``metallic``.

Not carried over to the IR: colour textures, anisotropy (exported meshes have no tangent frame
matching Blender's) and clear coats over metal. The scene's area lights are visible-band
lamps and emit no IR; a uniform ambient IR level per lighting level stands in for daylight
and incandescent light. Radiometric units are arbitrary: the projector delivers
``projector_power`` on the dot centres at 1 m, and only ratios matter under auto exposure.
"""

from __future__ import annotations

import copy
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from realdata.camera import Intrinsics, pixel_rays
from synth.camera_models import StereoCameraModel
from synth.parts import build_mesh
from synth.projector_pattern import make_pattern
from synth.scenes import MaterialSpec, SceneSpec

# Complex refractive index (n, k) at 850 nm, rounded; normal-incidence reflectance in the
# comment. Read off refractiveindex.info (Rakic 1998 for Al and Cr, Johnson & Christy 1974 for
# Cu, Fe, Ni, Ag, Au; alloys and oxides approximate).
METAL_IOR_850NM: dict[str, tuple[float, float]] = {
    "Al": (2.80, 8.45),  # 0.87
    "Ag": (0.04, 5.80),  # 0.99
    "Au": (0.16, 5.30),  # 0.98
    "Cu": (0.26, 5.26),  # 0.96
    "brass": (0.50, 5.00),  # 0.93
    "Cr": (3.70, 4.30),  # 0.64
    "Fe": (2.90, 3.35),  # 0.56
    "stainless": (2.90, 4.00),  # 0.63
    "Ni": (2.50, 4.60),  # 0.70
    "Zn": (1.90, 5.10),  # 0.78
    "Fe3O4": (2.30, 0.60),  # 0.18, black oxide finish
}
PRESET_METAL: dict[str, str] = {
    "steel": "Fe",
    "aluminium": "Al",
    "chrome": "Cr",
    "brass": "brass",
    "copper": "Cu",
    "brushed_stainless": "stainless",
    "zinc_plated": "Zn",
    "black_oxide": "Fe3O4",
    "painted_metal": "Al",  # aluminium flakes
    "metal": "Fe",  # the metal-sheet table
}
"""Material preset name -> metal of :data:`METAL_IOR_850NM`; other metals are ``Fe``."""


@dataclass(frozen=True)
class IRMaterialConfig:
    """How visible-band materials are seen in the near infrared."""

    albedo_floor: float = 0.25
    """IR albedo of a black dielectric: most paints and plastics reflect more in the NIR
    than their visible colour suggests."""
    albedo_gain: float = 0.65
    """IR albedo added per unit of visible luminance (white 0.8 -> 0.77)."""
    lambertian_roughness: float = 0.9
    """Dielectrics at or above this roughness are Lambertian (no specular interface)."""


def ir_albedo(m: MaterialSpec, cfg: IRMaterialConfig) -> float:
    """IR albedo in [0, 1] of a dielectric from its linear visible colour."""
    r, g, b = m.base_color
    lum = 0.2126 * r + 0.7152 * g + 0.0722 * b
    return float(np.clip(cfg.albedo_floor + cfg.albedo_gain * lum, 0.0, 1.0))


def ir_bsdf(m: MaterialSpec, cfg: IRMaterialConfig) -> dict:
    """The Mitsuba BSDF dict of a material in the IR (see the module docstring)."""
    alpha = max(m.roughness, 0.0) ** 2
    metal = PRESET_METAL.get(m.name, "Fe")
    eta, k = METAL_IOR_850NM[metal]
    if alpha < 1e-3:
        conductor = {"type": "conductor", "eta": eta, "k": k}
    else:
        conductor = {
            "type": "roughconductor",
            "distribution": "ggx",
            "alpha": alpha,
            "eta": eta,
            "k": k,
        }
    albedo = ir_albedo(m, cfg)
    if m.roughness >= cfg.lambertian_roughness:
        dielectric = {"type": "diffuse", "reflectance": albedo}
    else:
        dielectric = {
            "type": "roughplastic",
            "distribution": "ggx",
            "alpha": max(alpha, 1e-3),
            "int_ior": 1.5,
            "diffuse_reflectance": albedo,
            "nonlinear": False,
        }
    if m.metallic >= 1.0:
        return conductor
    if m.metallic <= 0.0:
        return dielectric
    return {
        "type": "blendbsdf",
        "weight": float(m.metallic),
        "bsdf_0": dielectric,
        "bsdf_1": conductor,
    }


CV_TO_MITSUBA = np.diag([-1.0, -1.0, 1.0, 1.0])
"""Right-multiply an OpenCV camera-to-world pose to get Mitsuba's (x left, y up, z forward)."""


def perspective_params(fx: float, width: int, height: int, cx: float, cy: float) -> dict:
    """Mitsuba ``perspective`` fields for a pinhole with square pixels (OpenCV ``cx, cy``).

    Mitsuba puts pixel ``i``'s centre at ``i + 0.5`` and moves the image content by
    ``-offset * size`` pixels, so ``offset = ((size - 1) / 2 - c) / size``.
    """
    return {
        "fov": math.degrees(2 * math.atan(width / 2 / fx)),
        "fov_axis": "x",
        "principal_point_offset_x": ((width - 1) / 2 - cx) / width,
        "principal_point_offset_y": ((height - 1) / 2 - cy) / height,
    }


def scene_meshes(spec: SceneSpec) -> list[tuple[str, trimesh.Trimesh, MaterialSpec]]:
    """(name, mesh in world coordinates, material) of the table, its backdrop boxes and every
    part, as Blender builds them."""
    meshes = []
    for name, size, centre in spec.static_boxes():
        box = trimesh.creation.box(size)
        box.apply_translation(centre)
        meshes.append((name, box, spec.table.material))
    for obj in spec.objects:
        mesh = build_mesh(obj.mesh).copy()
        mesh.apply_transform(np.asarray(obj.T_world_obj, np.float64))
        meshes.append((f"object_{obj.instance_id:04d}", mesh, obj.material))
    return meshes


def raycast_passes(
    spec: SceneSpec, T_world_cam: np.ndarray, intr: Intrinsics
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geometry passes of the scene's meshes by ray casting through pixel centres (Embree
    when ``embreex`` is there), without Blender.

    Returns:
        depth: (H, W) float32 true z-depth, metres, 0 = no surface.
        normals: (H, W, 3) float32 unit face normals in the camera frame (OpenCV axes),
            facing the camera.
        instance: (H, W) uint16, the part's ``instance_id``, 0 = table or nothing.
    """
    meshes = scene_meshes(spec)
    mesh = trimesh.util.concatenate([m for _, m, _ in meshes])

    def instance_id(name: str) -> int:  # parts are object_<id>; table and backdrop are 0
        return int(name.split("_")[1]) if name.startswith("object_") else 0

    ids = np.concatenate([np.full(len(m.faces), instance_id(n), np.uint16) for n, m, _ in meshes])
    T = np.asarray(T_world_cam, np.float64)
    rays = pixel_rays(intr).reshape(-1, 3)
    dirs = rays @ T[:3, :3].T
    origins = np.broadcast_to(T[:3, 3], dirs.shape)
    hits, ray_idx, tri = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    n_px = intr.width * intr.height
    depth = np.zeros(n_px)
    normals = np.zeros((n_px, 3))
    instance = np.zeros(n_px, np.uint16)
    # z along the optical axis: the hit's offset projected on the camera's z axis.
    depth[ray_idx] = (hits - T[:3, 3]) @ T[:3, 2]
    n_cam = mesh.face_normals[tri] @ T[:3, :3]
    facing = (n_cam * rays[ray_idx]).sum(-1) > 0
    n_cam[facing] *= -1
    normals[ray_idx] = n_cam
    instance[ray_idx] = ids[tri]
    shape = (intr.height, intr.width)
    return (
        depth.reshape(shape).astype(np.float32),
        normals.reshape(*shape, 3).astype(np.float32),
        instance.reshape(shape),
    )


def raycast_depth(spec: SceneSpec, T_world_cam: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(H, W) float32 true z-depth of the scene's meshes, metres (see :func:`raycast_passes`)."""
    return raycast_passes(spec, T_world_cam, intr)[0]


class IRSceneRenderer:
    """One scene's meshes in Mitsuba, rendered as IR pairs from any of its views.

    Args:
        spec: the scene.
        cam: the camera model (its geometry must be the scene's ``sensor``).
        ir_width: IR image width, pixels (0: the camera's native width).
        spp: samples per pixel.
        ambient: uniform ambient IR radiance, in units of ``projector_power``.
        materials: visible-to-IR material mapping.
        variant: Mitsuba variant (see :mod:`synth._mitsuba`).
        max_depth: path length limit (3 = one inter-reflection between surfaces).
        workdir: folder for the exported meshes (default: a temporary folder, removed by
            :meth:`close`).
    """

    def __init__(
        self,
        spec: SceneSpec,
        cam: StereoCameraModel,
        ir_width: int = 0,
        spp: int = 16,
        ambient: float = 0.02,
        materials: IRMaterialConfig = IRMaterialConfig(),
        variant: str = "auto",
        max_depth: int = 4,
        workdir: str | Path | None = None,
    ):
        from synth._mitsuba import import_mitsuba

        self.mi = mi = import_mitsuba(variant)
        self.spec, self.cam, self.spp = spec, cam, spp
        self.intrinsics = cam.ir_intrinsics(ir_width)
        self._tmp = None
        if workdir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix=f"{spec.scene_id}-ir-")
            workdir = self._tmp.name
        workdir = Path(workdir)
        workdir.mkdir(parents=True, exist_ok=True)
        intr = self.intrinsics
        film = {
            "type": "hdrfilm",
            "width": intr.width,
            "height": intr.height,
            "pixel_format": "luminance",
            "rfilter": {"type": "gaussian"},
        }
        sensor = {
            "type": "perspective",
            "near_clip": 0.01,
            "far_clip": 100.0,
            "film": film,
            "sampler": {"type": "independent", "sample_count": spp},
            **perspective_params(intr.fx, intr.width, intr.height, intr.cx, intr.cy),
        }
        pattern = make_pattern(cam)
        scene: dict = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": max_depth},
            "projector": {
                "type": "projector",
                "irradiance": {
                    "type": "bitmap",
                    "bitmap": mi.Bitmap(pattern[..., None]),
                    "raw": True,
                    "filter_type": "bilinear",
                },
                "fov": cam.projector_hfov_deg,
                "scale": cam.projector_power,
            },
        }
        if ambient > 0:
            scene["ambient"] = {"type": "constant", "radiance": float(ambient)}
        for name, mesh, material in scene_meshes(spec):
            path = workdir / f"{name}.ply"
            mesh.export(path)
            scene[name] = {
                "type": "ply",
                "filename": str(path),
                "face_normals": True,
                "bsdf": ir_bsdf(material, materials),
            }
        self.scene = mi.load_dict(scene)
        self.params = mi.traverse(self.scene)
        # Sensors are loaded on their own: Mitsuba 3.9 returns the first of two scene sensors
        # twice from ``scene.sensors()``.
        self.sensors = {
            name: mi.load_dict(copy.deepcopy(sensor)) for name in ("ir_left", "ir_right")
        }
        self.sensor_params = {name: mi.traverse(s) for name, s in self.sensors.items()}

    def render(self, view_index: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(left, right): (H, W) float32 IR radiance of view ``view_index``'s imagers.

        ``seed`` seeds Mitsuba's sampler (the two imagers get ``seed`` and ``seed + 1``).
        """
        mi = self.mi
        view = self.spec.views[view_index]
        T_world_cam = np.asarray(view.T_world_cam, np.float64)
        sensor = self.spec.sensor
        poses = {side: T_world_cam @ sensor.T_cam_ir(side) for side in ("left", "right")}
        T_proj = np.eye(4)
        T_proj[:3, 3] = sensor.projector_offset_m
        poses["projector"] = T_world_cam @ T_proj
        self.params["projector.to_world"] = mi.Transform4f(
            (poses["projector"] @ CV_TO_MITSUBA).tolist()
        )
        self.params.update()
        for side in ("left", "right"):
            p = self.sensor_params[f"ir_{side}"]
            p["to_world"] = mi.Transform4f((poses[side] @ CV_TO_MITSUBA).tolist())
            p.update()
        out = []
        for k, name in enumerate(("ir_left", "ir_right")):
            img = mi.render(self.scene, sensor=self.sensors[name], seed=int(seed) + k, spp=self.spp)
            img = np.asarray(img, np.float32)
            out.append(img[..., 0] if img.ndim == 3 else img)
        return out[0], out[1]

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
