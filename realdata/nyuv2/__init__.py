"""NYU Depth v2 into the frame format, its depth degraded by a sparsifier (``realdata.sparsify``).

Sources, as published:

- The labeled set ``nyu_depth_v2_labeled.mat`` (MATLAB v7.3, i.e. HDF5). MATLAB stores arrays
  column-major, so h5py sees every array with its axes reversed: ``images`` (N, 3, W, H) uint8
  (MATLAB's H x W x 3 x N), ``depths`` (N, W, H) float metres, colorization-filled, no holes;
  ``rawDepths`` (N, W, H) float metres, 0 = no measurement; ``scenes`` (1, N) object references,
  each to a (n_chars, 1) uint16 char array (a cell array of strings, e.g. ``kitchen_0004``).
  Image ``k`` is ``images[k].transpose(2, 1, 0)`` -> (H, W, 3), its depth ``depths[k].T``.
- Ma & Karaman's sparse-to-dense folders: ``nyudepthv2/train/<scene>/<id>.h5`` and
  ``nyudepthv2/val/official/<id>.h5``, each with ``rgb`` (3, H, W) uint8 and ``depth`` (H, W)
  float32 metres (filled). The scene is the file's folder name (``official`` for the 654 frames
  of the official test split, whose rooms are not named); the split is the ``train`` or ``val``
  folder above it.

Both readers accept any image size and raise :class:`~realdata.frames.FrameError` naming the
file and the problem: a missing dataset key, a wrong shape or dtype, depth that is plainly
not metres (a valid median outside the frame format's working range, with the likely unit
mistake named, as every producer checks it), or depth with no valid pixel.

Intrinsics: NYU's toolbox (``camera_params.m``) publishes the Kinect colour camera as
fx 518.857901, fy 519.469611, cx 325.582449, cy 253.736166 for 640x480, and its own code uses
them 1-based: ``rgb_plane2rgb_world`` back-projects ``meshgrid(1:W, 1:H) - cx``, and
``project_depth_map`` registers depth into MATLAB pixel ``round(fx x / z + cx)``. In this
project's OpenCV convention (the top-left pixel centre is (0, 0)) the principal point is
therefore one pixel less: :data:`NYU_INTRINSICS` has cx 324.582449, cy 252.736166. (Much
Python code, e.g. Metric3D's NYU demo, uses the published numbers unchanged, which is a one
pixel shift.) A source that is not 640x480 is taken to be the full frame resampled, and gets
``NYU_INTRINSICS.resized``.

Import (:func:`import_nyuv2`), per frame: optional crop, optional resize (RGB by area, depth by
nearest neighbour so no depths mix across edges; the picked source pixel may lie up to half a
source pixel from the destination centre, which the pixel-area intrinsics do not model),
rescaling so the median valid depth is ``target_median_m`` (the paper brings NYU to the working
range of ~1 m; the factor is recorded in ``camera.json``'s ``sensor``), then pixels beyond what
0.1 mm units can hold (6.5535 m) are set to 0 in both depths and counted in ``sensor``. The
dense depth becomes ``depth_gt``, the sparsified one ``depth_raw``. Frame ``k`` of the source
(the index in the .mat; the position in the sorted file list of an h5 folder) is sparsified with
the generator ``SeedSequence([seed, k])``, so reruns reproduce. Splits are by scene: the
source's (h5 folders) or, without one (the labeled .mat, or ``split: fraction``), each scene is
``val`` when a hash of (seed, scene) falls below ``val_fraction``; no scene is in both splits.
Without ``scenes`` in the .mat, every frame is its own scene (``frame_<k>``), so such a split
cannot keep a room's frames together.

Modules: :mod:`~realdata.nyuv2.config` (constants, config, sample), :mod:`~realdata.nyuv2.readers`
(the ``.mat`` and ``.h5`` layouts), :mod:`~realdata.nyuv2.importer` (samples, import, CLI).
"""

from realdata.nyuv2.config import (
    DOMAIN,
    LICENCE,
    MAX_DEPTH_M,
    NYU_INTRINSICS,
    NYU_PUBLISHED_COLOR,
    NYUv2Config,
    NYUv2Sample,
)
from realdata.nyuv2.importer import (
    add_parser,
    cmd_nyuv2,
    import_nyuv2,
    iter_nyuv2_samples,
    rescale_depth,
    source_intrinsics,
)
from realdata.nyuv2.readers import (
    check_metres,
    iter_h5_folder,
    iter_labeled_mat,
    list_h5_files,
    read_h5_frame,
    read_mat_scenes,
    split_from_path,
)

__all__ = [
    "DOMAIN",
    "LICENCE",
    "MAX_DEPTH_M",
    "NYU_INTRINSICS",
    "NYU_PUBLISHED_COLOR",
    "NYUv2Config",
    "NYUv2Sample",
    "add_parser",
    "check_metres",
    "cmd_nyuv2",
    "import_nyuv2",
    "iter_h5_folder",
    "iter_labeled_mat",
    "iter_nyuv2_samples",
    "list_h5_files",
    "read_h5_frame",
    "read_mat_scenes",
    "rescale_depth",
    "source_intrinsics",
    "split_from_path",
]
