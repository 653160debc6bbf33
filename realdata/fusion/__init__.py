"""TSDF ground truth for multi-view captures: fuse every view of a scene, ray-cast it back.

For a static rig of calibrated cameras, the ground truth of one view is the surface that all
views agree on. :func:`fuse_views` integrates the measured depth of every view into an
Open3D ``VoxelBlockGrid`` TSDF and extracts its triangle mesh (marching cubes);
:func:`render_view` ray-casts that mesh into a view (``RaycastingScene``) and reads, for each
pixel, how many observations the TSDF has at the surface it hit (the confidence).
:func:`fuse_dataset` does this for every scene of a frame-format dataset and writes a new
dataset whose ``depth_gt`` is the fused re-projection.

Conventions (DESIGN.md): metres, OpenCV axes, ``T_world_cam`` camera-to-world, depth z along
the optical axis, 0 = invalid. Open3D's own conventions are converted here and nowhere else:

- Open3D reads a voxel's depth at pixel ``int(u)`` (truncation) of its projection
  ``u = fx x / z + cx``, i.e. it puts pixel ``i``'s centre at ``i + 0.5``; the project puts it
  at ``i`` (:mod:`realdata.camera`). The intrinsics given to Open3D's integration therefore
  have ``cx + 0.5, cy + 0.5``, so that each voxel reads its nearest pixel.
- Rays are built here through the project's pixel centres (not with
  ``RaycastingScene.create_rays_pinhole``, which casts through ``u + 0.5``), with directions
  whose camera-frame z is 1, so the hit distance is the z depth.
- ``VoxelBlockGrid.ray_cast`` reads about half a voxel too deep (DEPENDENCIES.md); the
  extracted mesh is ray-cast instead.
- Open3D keeps voxels whose weight is strictly above its threshold; weights are counts of
  observations, so ``FusionConfig.weight_threshold`` (inclusive) is passed minus 0.5.

Voxel ``(i, j, k)`` of the grid lies at ``(i, j, k) * voxel_m`` in world coordinates; each
integrated view adds 1 to the weight of every voxel it updates (the voxels in front of its
measured surface and up to the truncation distance behind it, within the blocks near its
surface).

Modules: :mod:`~realdata.fusion.tsdf` (fusion of views, rendering the surface back) and
:mod:`~realdata.fusion.dataset` (a dataset fused scene by scene, ``realdata fuse``).
"""

from realdata.fusion.dataset import add_parser, cmd_fuse, depth_errors, fuse_dataset
from realdata.fusion.tsdf import (
    FusedScene,
    FusionConfig,
    FusionError,
    View,
    fuse_views,
    open3d_intrinsics,
    render_view,
    save_mesh,
    voxel_linear_indices,
    voxel_weights,
)

__all__ = [
    "FusedScene",
    "FusionConfig",
    "FusionError",
    "View",
    "add_parser",
    "cmd_fuse",
    "depth_errors",
    "fuse_dataset",
    "fuse_views",
    "open3d_intrinsics",
    "render_view",
    "save_mesh",
    "voxel_linear_indices",
    "voxel_weights",
]
