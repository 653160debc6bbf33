"""TSDF fusion of a scene's views with Open3D, and the fused surface rendered back into a view
(depth, observation weight)."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from realdata.camera import Intrinsics, pixel_rays

if TYPE_CHECKING:
    import open3d

# Images of a source frame that fusion makes anew instead of copying.
REMADE_IMAGES = ("depth_true", "confidence")


def open3d_module():
    """The ``open3d`` module, imported on first use (it takes about 1.5 s to import)."""
    import open3d

    return open3d


class FusionError(RuntimeError):
    """Fusion produced no surface (no valid depth, or nothing above the weight threshold)."""


@dataclass(frozen=True)
class FusionConfig:
    """TSDF fusion and ray-casting parameters (the YAML keys of ``realdata fuse --config``).

    Attributes:
        voxel_m: voxel edge length, metres.
        truncation_voxels: TSDF truncation distance in voxels (``sdf_trunc = truncation_voxels
            * voxel_m`` metres); should exceed the depth noise.
        depth_max_m: measured depth beyond this (metres) is not integrated.
        block_resolution: voxels along each edge of a hashed voxel block.
        block_count: initial capacity of the block hash map, in blocks (each holds
            ``block_resolution**3`` voxels of 8 bytes, 20 with colour); 0 = sized from the views
            (Open3D grows it by rehashing if it is too small, which is slow).
        weight_threshold: minimum voxel weight (observations, inclusive) for a voxel to take
            part in the extracted mesh.
        min_views_for_surface: minimum weight (observations) at a ray's hit for
            :func:`render_view` to keep the pixel; below it the pixel is a hole.
        device: Open3D device of the voxel grid, ``"CPU:0"`` or ``"CUDA:0"`` (the ray casting
            runs on the CPU).
        integrate_color: also fuse the RGB images (when every view has one), for a coloured
            mesh; costs 12 more bytes a voxel.
    """

    voxel_m: float = 0.004
    truncation_voxels: float = 5.0
    depth_max_m: float = 3.0
    block_resolution: int = 16
    block_count: int = 0
    weight_threshold: float = 1.0
    min_views_for_surface: int = 1
    device: str = "CPU:0"
    integrate_color: bool = True

    def __post_init__(self) -> None:
        if not self.voxel_m > 0:
            raise ValueError(f"voxel_m must be positive, got {self.voxel_m}")
        if not self.truncation_voxels >= 1:
            raise ValueError(f"truncation_voxels must be >= 1, got {self.truncation_voxels}")
        if not self.depth_max_m > 0:
            raise ValueError(f"depth_max_m must be positive, got {self.depth_max_m}")
        if self.block_resolution < 2:
            raise ValueError(f"block_resolution must be >= 2, got {self.block_resolution}")
        if self.block_count < 0:
            raise ValueError(f"block_count must be >= 0, got {self.block_count}")
        if not self.weight_threshold >= 1:
            raise ValueError(f"weight_threshold must be >= 1, got {self.weight_threshold}")
        if self.min_views_for_surface < 1:
            raise ValueError(
                f"min_views_for_surface must be >= 1, got {self.min_views_for_surface}"
            )
        if self.device.split(":")[0] not in ("CPU", "CUDA"):
            raise ValueError(f"device must be 'CPU:n' or 'CUDA:n', got {self.device!r}")

    @property
    def sdf_trunc_m(self) -> float:
        """TSDF truncation distance, metres."""
        return self.truncation_voxels * self.voxel_m


# One view to fuse: (depth (H, W) float32 m, rgb (H, W, 3) uint8 or None, intrinsics, T_world_cam).
View = tuple[np.ndarray, np.ndarray | None, Intrinsics, np.ndarray]


@dataclass
class FusedScene:
    """The fused TSDF of a scene and what ray casting it needs.

    Attributes:
        cfg: the parameters it was fused with.
        vbg: the Open3D ``VoxelBlockGrid`` (attributes ``tsdf``, ``weight``, maybe ``color``).
        mesh: the extracted ``open3d.t.geometry.TriangleMesh`` on the CPU, world metres.
        raycaster: ``open3d.t.geometry.RaycastingScene`` holding ``mesh``.
        views: number of views integrated.
        seconds: wall time of ``integrate`` (all views, with block allocation) and ``extract``.
    """

    cfg: FusionConfig
    vbg: open3d.t.geometry.VoxelBlockGrid
    mesh: open3d.t.geometry.TriangleMesh
    raycaster: open3d.t.geometry.RaycastingScene
    views: int
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def triangles(self) -> int:
        return int(self.mesh.triangle.indices.shape[0])


def open3d_intrinsics(intr: Intrinsics) -> np.ndarray:
    """(3, 3) float64 camera matrix for Open3D's integration: ``cx + 0.5, cy + 0.5`` (see the
    module docstring), so that a voxel projecting within half a pixel of a pixel centre reads
    that pixel."""
    K = intr.K.copy()
    K[0, 2] += 0.5
    K[1, 2] += 0.5
    return K


def _check_view(i: int, view: View) -> tuple[np.ndarray, np.ndarray | None, Intrinsics, np.ndarray]:
    depth, rgb, intr, T = view
    depth = np.asarray(depth, np.float32)
    if depth.shape != (intr.height, intr.width):
        raise ValueError(f"view {i}: depth shape {depth.shape} != {intr.height}x{intr.width}")
    if not np.all(np.isfinite(depth)) or np.any(depth < 0):
        raise ValueError(f"view {i}: depth must be finite and >= 0 (0 = invalid)")
    if rgb is not None:
        rgb = np.asarray(rgb)
        if rgb.shape != (intr.height, intr.width, 3) or rgb.dtype != np.uint8:
            raise ValueError(f"view {i}: rgb must be (H, W, 3) uint8, got {rgb.dtype} {rgb.shape}")
    T = np.asarray(T, np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"view {i}: T_world_cam must be a finite 4x4 matrix")
    return np.ascontiguousarray(depth), rgb, intr, T


def fuse_views(views: Sequence[View], cfg: FusionConfig | None = None) -> FusedScene:
    """Integrate the views into one TSDF and extract its mesh.

    Args:
        views: ``(depth, rgb, intrinsics, T_world_cam)`` each: depth (H, W) float32 metres, z
            along the optical axis, 0 = invalid; rgb (H, W, 3) uint8 or None; T_world_cam
            (4, 4) camera-to-world, OpenCV axes, metres. Sizes may differ between views.
        cfg: fusion parameters (defaults when None).

    Returns:
        The fused scene, ready for :func:`render_view`.

    Raises:
        ValueError: a view of the wrong shape, dtype or values.
        FusionError: no valid depth at all, or no surface above the weight threshold.
    """
    o3d = open3d_module()
    o3c = o3d.core
    cfg = cfg or FusionConfig()
    if not views:
        raise FusionError("no views to fuse")
    checked = [_check_view(i, v) for i, v in enumerate(views)]
    if not any(np.any((d > 0) & (d <= cfg.depth_max_m)) for d, *_ in checked):
        raise FusionError(f"no view has valid depth within depth_max_m={cfg.depth_max_m} m")
    device = o3c.Device(cfg.device)
    color = cfg.integrate_color and all(rgb is not None for _, rgb, _, _ in checked)
    names = ("tsdf", "weight", "color") if color else ("tsdf", "weight")
    dtypes = (o3c.float32,) * len(names)
    channels = ([1], [1], [3])[: len(names)]

    t0 = time.perf_counter()
    frames = []
    for depth, rgb, intr, T in checked:
        depth_img = o3d.t.geometry.Image(o3c.Tensor(depth, device=device))
        color_img = None
        if color:
            rgb_f = np.ascontiguousarray(rgb, dtype=np.float32) / np.float32(255.0)
            color_img = o3d.t.geometry.Image(o3c.Tensor(rgb_f, device=device))
        K = o3c.Tensor(open3d_intrinsics(intr))
        extrinsic = o3c.Tensor(np.linalg.inv(T))  # world-to-camera
        frames.append((depth_img, color_img, K, extrinsic))
    # The blocks each view touches; computing them needs a grid of the same geometry only.
    probe = o3d.t.geometry.VoxelBlockGrid(
        names[:2], dtypes[:2], channels[:2], cfg.voxel_m, cfg.block_resolution, 1, device
    )
    block_coords = [
        probe.compute_unique_block_coordinates(
            depth_img, K, ext, 1.0, cfg.depth_max_m, cfg.truncation_voxels
        )
        for depth_img, _, K, ext in frames
    ]
    capacity = cfg.block_count
    if capacity == 0:
        # Open3D reserves room for a whole view's blocks before it drops those it already
        # holds, so the union alone is not enough to avoid a rehash.
        union = np.unique(np.concatenate([b.cpu().numpy() for b in block_coords]), axis=0)
        capacity = len(union) + max(int(b.shape[0]) for b in block_coords) + 64
    vbg = o3d.t.geometry.VoxelBlockGrid(
        names, dtypes, channels, cfg.voxel_m, cfg.block_resolution, capacity, device
    )
    for (depth_img, color_img, K, ext), coords in zip(frames, block_coords, strict=True):
        if coords.shape[0] == 0:
            continue
        # depth_scale 1.0: the images hold metres already; depth_max is in metres too.
        if color_img is not None:
            vbg.integrate(
                coords, depth_img, color_img, K, ext, 1.0, cfg.depth_max_m, cfg.truncation_voxels
            )
        else:
            vbg.integrate(coords, depth_img, K, ext, 1.0, cfg.depth_max_m, cfg.truncation_voxels)
    t_integrate = time.perf_counter() - t0

    t0 = time.perf_counter()
    try:
        # Open3D keeps weights strictly above its threshold: weights are integer counts.
        mesh = vbg.extract_triangle_mesh(cfg.weight_threshold - 0.5)
    except RuntimeError as err:  # 0.20 raises on an empty mesh instead of returning one
        raise FusionError(
            f"no surface with weight >= {cfg.weight_threshold} ({len(views)} views): {err}"
        ) from err
    mesh = mesh.cpu()
    if mesh.triangle.indices.shape[0] == 0:
        raise FusionError(f"no surface with weight >= {cfg.weight_threshold}")
    raycaster = o3d.t.geometry.RaycastingScene()
    raycaster.add_triangles(mesh)
    t_extract = time.perf_counter() - t0
    return FusedScene(
        cfg=cfg,
        vbg=vbg,
        mesh=mesh,
        raycaster=raycaster,
        views=len(views),
        seconds={"integrate": t_integrate, "extract": t_extract},
    )


def voxel_linear_indices(fused: FusedScene, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the voxel nearest to each point lives in the grid's attribute buffers.

    Args:
        points: (N, 3) world coordinates, metres.

    Returns:
        index: (N,) int64 index into an attribute flattened to (block_count * res**3, C)
            (``buf * res**3 + z * res**2 + y * res + x``, x fastest); 0 where ``found`` is False.
        found: (N,) bool, whether that voxel's block is allocated.
    """
    o3c = open3d_module().core
    res = fused.cfg.block_resolution
    vox = np.rint(np.asarray(points, np.float64) / fused.cfg.voxel_m).astype(np.int64)
    block = np.floor_divide(vox, res)
    local = vox - block * res
    keys = o3c.Tensor(block.astype(np.int32), device=fused.vbg.hashmap().device)
    buf, found = fused.vbg.hashmap().find(keys)
    buf = buf.cpu().numpy().astype(np.int64)
    found = found.cpu().numpy().astype(bool)
    index = buf * res**3 + local[:, 2] * res**2 + local[:, 1] * res + local[:, 0]
    return np.where(found, index, 0), found


def voxel_weights(fused: FusedScene, points: np.ndarray) -> np.ndarray:
    """(N,) float32 TSDF weight (observations) of the voxel nearest to each (N, 3) world point
    (metres); 0 where no block is allocated."""
    o3c = open3d_module().core
    if len(points) == 0:
        return np.zeros(0, np.float32)
    index, found = voxel_linear_indices(fused, points)
    weight = fused.vbg.attribute("weight").reshape((-1,))
    picked = weight[o3c.Tensor(index, device=weight.device)].cpu().numpy()
    return np.where(found, picked, 0.0).astype(np.float32)


def render_view(
    fused: FusedScene, intr: Intrinsics, T_world_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast the fused mesh into a view.

    Rays go through the project's pixel centres (pixel ``(u, v)`` at ``(u, v)``, see
    :mod:`realdata.camera`). A pixel is a hole (0) where its ray hits nothing, hits the back
    of a surface (a surface seen from behind would not be visible), or hits where the weight
    is below ``cfg.min_views_for_surface``.

    Args:
        intr: intrinsics of the view.
        T_world_cam: (4, 4) camera-to-world pose, OpenCV axes, metres.

    Returns:
        depth: (H, W) float32 z-depth of the fused surface, metres, 0 = no surface.
        confidence: (H, W) uint16, the TSDF weight (number of observations) of the voxel
            nearest to the hit, rounded and clipped to uint16; 0 where depth is 0.
    """
    o3c = open3d_module().core
    T = np.asarray(T_world_cam, np.float64)
    dirs = pixel_rays(intr).reshape(-1, 3) @ T[:3, :3].T  # camera-frame z = 1
    origins = np.broadcast_to(T[:3, 3], dirs.shape)
    rays = np.concatenate([origins, dirs], axis=1).astype(np.float32)
    ans = fused.raycaster.cast_rays(o3c.Tensor(rays))
    t_hit = ans["t_hit"].numpy().astype(np.float64)
    normals = ans["primitive_normals"].numpy().astype(np.float64)
    # The extracted mesh's triangles face the side the surface was seen from.
    hit = np.isfinite(t_hit) & (np.einsum("ij,ij->i", normals, dirs) < 0)
    weight = np.zeros(len(t_hit), np.float32)
    weight[hit] = voxel_weights(fused, T[:3, 3] + dirs[hit] * t_hit[hit, None])
    keep = hit & (weight >= fused.cfg.min_views_for_surface)
    shape = (intr.height, intr.width)
    depth = np.where(keep, t_hit, 0.0).astype(np.float32).reshape(shape)
    confidence = np.where(keep, np.clip(np.rint(weight), 1, 65535), 0).astype(np.uint16)
    return depth, confidence.reshape(shape)


def save_mesh(fused: FusedScene, path: str | Path) -> None:
    """Write the fused mesh as a binary PLY (world metres; vertex colours if fused) atomically."""
    o3d = open3d_module()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.ply")
    legacy = fused.mesh.to_legacy()
    if legacy.has_vertex_colors():  # averaged colours can leave [0, 1] by rounding
        colors = np.clip(np.asarray(legacy.vertex_colors), 0.0, 1.0)
        legacy.vertex_colors = o3d.utility.Vector3dVector(colors)
    if not o3d.io.write_triangle_mesh(str(tmp), legacy, write_ascii=False):
        raise FusionError(f"{path}: could not write the mesh")
    os.replace(tmp, path)
