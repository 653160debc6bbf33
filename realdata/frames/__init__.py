"""The one on-disk frame format (DESIGN.md, "The frame format"), its writer and its reader.

Layout::

    <dataset>/dataset.json                      name, domain, format version, generator, licence
    <dataset>/frames.jsonl                      one line per complete frame
    <dataset>/scenes/<scene>/scene.json         SceneSpec or capture description
    <dataset>/scenes/<scene>/<view>/rgb.png     uint8 sRGB
    <dataset>/scenes/<scene>/<view>/depth_raw.png, depth_gt.png   uint16, depth_scale m/unit
    <dataset>/scenes/<scene>/<view>/camera.json
    optional: depth_true.png, normals.png (uint16 from [-1, 1]), instance.png, material.png,
              ir_left.png, ir_right.png

Every file is written under a temporary name and renamed; a frame enters ``frames.jsonl``
only after all its files exist, so a reader never sees half a frame and a rerun of a killed
writer repairs what it left. The reader validates every file it opens and raises
:class:`FrameError` naming the file and the problem.

Modules: :mod:`~realdata.frames.io` (atomic writes, JSON, PNG), :mod:`~realdata.frames.encoding`
(depth and normals in PNGs, the units check), :mod:`~realdata.frames.records` (constants,
records), :mod:`~realdata.frames.writing` (:class:`DatasetWriter`),
:mod:`~realdata.frames.reading`, :mod:`~realdata.frames.labels` (objects and material names).
"""

from realdata.frames.encoding import (
    BEYOND_FORMAT_KEY,
    UINT16_MAX,
    WORKING_RANGE_M,
    check_depth_units,
    decode_depth,
    decode_normals,
    drop_beyond_format,
    encode_depth,
    encode_normals,
    max_depth_m,
    quantize_depth,
    working_range,
)
from realdata.frames.io import (
    FrameError,
    atomic_write_bytes,
    atomic_write_json,
    json_line,
    json_safe,
    read_png,
    write_png,
)
from realdata.frames.labels import frame_labels, material_names, scene_labels, scene_objects
from realdata.frames.reading import (
    iter_frames,
    load_frame,
    read_camera,
    read_dataset_meta,
    read_manifest,
    report_broken_frame,
)
from realdata.frames.records import (
    DOMAINS,
    FORMAT_VERSION,
    OPTIONAL_IMAGES,
    SPLITS,
    SYNTHETIC_DEPTH_SCALE,
    Frame,
    FrameRecord,
)
from realdata.frames.writing import DatasetWriter, write_frame_files, write_scene_json

__all__ = [
    "BEYOND_FORMAT_KEY",
    "DOMAINS",
    "DatasetWriter",
    "FORMAT_VERSION",
    "Frame",
    "FrameError",
    "FrameRecord",
    "OPTIONAL_IMAGES",
    "SPLITS",
    "SYNTHETIC_DEPTH_SCALE",
    "UINT16_MAX",
    "WORKING_RANGE_M",
    "atomic_write_bytes",
    "atomic_write_json",
    "check_depth_units",
    "decode_depth",
    "decode_normals",
    "drop_beyond_format",
    "encode_depth",
    "encode_normals",
    "frame_labels",
    "iter_frames",
    "json_line",
    "json_safe",
    "load_frame",
    "material_names",
    "max_depth_m",
    "quantize_depth",
    "read_camera",
    "read_dataset_meta",
    "read_manifest",
    "read_png",
    "report_broken_frame",
    "scene_labels",
    "scene_objects",
    "working_range",
    "write_frame_files",
    "write_png",
    "write_scene_json",
]
