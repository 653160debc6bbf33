"""Build the real validation sets from ``../shared/realdata-samples`` (nothing of it is copied
into the project; the datasets go to ``--out``).

    .venv/bin/python bench/real_set.py --samples ../shared/realdata-samples --out DATA/real

Every sample frame is brought in with ``realdata import --layout files`` and a spec written
to ``OUT/specs/`` (the sample's files are read where they are, in their own encodings:
millimetres, 1/5000 m, 0.1 mm with 65535 invalid, SUN RGB-D's rotated bits); the D415 frame's
depth is in its left-IR camera and is first registered to the colour camera with the unit's
own extrinsics (``synth.artifacts.stereo_matching.register_depth``, librealsense's align).
Then two scored sets, both real sensor data only:

- ``OUT/transfer``: hole transfer (:mod:`realdata.hole_transfer`): every frame of every
  sensor with the real hole mask of the first frame of each other sample of a similar aspect
  ratio (D415 <-> D435 at 16:9; Kinect v1, PrimeSense, Kinect v2 and the SUN / TUM frames at
  4:3); truth = the frame's own depth under the transferred holes.
- ``OUT/sevenscenes_fused``: the six 7-Scenes Kinect frames fused by TSDF with their poses
  (``realdata fuse``); truth = the fused surface seen by at least 2 views, scored in the
  frames' own holes.
- ``OUT/d415_stereo``: the target for ``synth tune`` on the D415: the unit's own depth (left IR
  camera, 640x360) as the measurement, against the project's SGBM of the unit's IR pair
  (``synth.artifacts.stereo_matching``, the +0.67 px disparity offset between the exported IR
  pair and the depth stream removed) as the reference surface. The reference is itself a
  stereo measurement, not truth: no scoring is done on it.

Intrinsics marked ``approximate`` in a spec are not shipped with the sample (Kinect v2,
ARKit, the TUM and SUN frames of Open3D's test data): they only set the pixel scale the
network runs at. Samples that are missing are reported and left out.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.real_stereo import D415_BASELINE_M, d415_figures  # noqa: E402
from realdata.camera import CameraInfo, Intrinsics  # noqa: E402
from realdata.frames import DatasetWriter, iter_frames, read_manifest  # noqa: E402
from realdata.fusion import FusionConfig, fuse_dataset  # noqa: E402
from realdata.hole_transfer import HoleMask, hole_mask, write_transfer_dataset  # noqa: E402
from realdata.importers import import_capture_layout  # noqa: E402
from synth.artifacts.stereo_matching import MatchConfig, match_disparity, register_depth  # noqa: E402

PRIMESENSE = {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5}
NYU = {"fx": 518.8579, "fy": 519.46961, "cx": 325.58245, "cy": 253.73617}
# NYU Depth v2's raw frames have no depth outside this box (registration, not sensor holes).
NYU_BOX = (45, 471, 41, 601)

# D415 of d3roma-d415 (SOURCE.md, intrinsics.txt of the unit): depth = left IR camera.
D415_DEPTH = Intrinsics(443.914642, 443.914642, 315.938354, 186.570435, 640, 360)
D415_COLOUR = {"fx": 454.445557, "fy": 453.388824, "cx": 312.513153, "cy": 173.245956}
D415_R_COLOUR_DEPTH = [
    [0.999998, -0.00216081, -2.12292e-05],
    [0.00216086, 0.999995, 0.00245079],
    [1.59334e-05, -0.00245083, 0.999997],
]
D415_T_COLOUR_DEPTH = [0.0150563241913915, 6.23119412921369e-05, -0.000343817780958489]


def specs(samples: Path, work: Path) -> dict[str, dict]:
    """The spec of every sample, by dataset name (``root`` is the sample's folder)."""
    o3d = samples / "open3d-testdata-rgbd"
    seven = samples / "tsdf-fusion-7scenes"
    return {
        "d415": {
            "root": str(work / "d415"),
            "sensor": {"model": "RealSense D415", "sample": "d3roma-d415"},
            "intrinsics": D415_COLOUR,
            "depth_scale": 0.001,
            "frames": [
                {
                    "rgb": str(samples / "d3roma-d415/assets_examples/0000_rgb.png"),
                    "depth": "0000_depth_registered.png",
                    "view": "0000",
                }
            ],
            "licence": "CC BY-NC 4.0 (d3roma)",
        },
        "d435": {
            "root": str(samples / "graspnet-realsense-d435"),
            "sensor": {"model": "RealSense D435", "sample": "graspnet-realsense-d435"},
            "intrinsics": {
                "fx": 631.54864502,
                "fy": 631.20751953,
                "cx": 638.43517329,
                "cy": 366.49904066,
            },
            "depth_scale": 0.001,
            "frames": [{"rgb": "color.png", "depth": "depth.png", "view": "0000"}],
            "licence": "GraspNet non-commercial research licence",
        },
        "nyu": {
            "root": str(samples / "metric3d-nyu-demo"),
            "sensor": {"model": "Kinect v1 (NYU Depth v2)", "sample": "metric3d-nyu-demo"},
            "intrinsics": NYU,
            "depth_scale": 0.001,
            "frames": [
                {"rgb": f"rgb/rgb_{n}.jpg", "depth": f"depth/sync_depth_{n}.png", "view": n}
                for n in ("00000", "00050", "00100")
            ],
            "licence": "NYU Depth v2 terms",
        },
        "redwood": {
            "root": str(o3d),
            "sensor": {"model": "PrimeSense (Redwood)", "sample": "open3d-testdata-rgbd"},
            "intrinsics": PRIMESENSE,
            "depth_scale": 0.001,
            "frames": [
                {"rgb": f"color/{n}.jpg", "depth": f"depth/{n}.png", "view": n}
                for n in ("00000", "00001", "00002", "00003", "00004")
            ],
            "licence": "Open3D test data (MIT); Redwood terms",
        },
        "tum": {
            "root": str(o3d / "other_formats"),
            "sensor": {
                "model": "Kinect v1 (TUM RGB-D)",
                "sample": "open3d-testdata-rgbd",
                "intrinsics": "approximate (PrimeSense default)",
            },
            "intrinsics": PRIMESENSE,
            "depth_scale": 0.0002,
            "frames": [{"rgb": "TUM_color.png", "depth": "TUM_depth.png", "view": "0000"}],
            "licence": "Open3D test data (MIT); TUM terms",
        },
        "sun": {
            "root": str(o3d / "other_formats"),
            "sensor": {
                "model": "SUN RGB-D sensor",
                "sample": "open3d-testdata-rgbd",
                "intrinsics": "approximate (PrimeSense default)",
            },
            "intrinsics": PRIMESENSE,
            "depth_scale": 0.001,
            "encoding": "sun",
            "frames": [{"rgb": "SUN_color.jpg", "depth": "SUN_depth.png", "view": "0000"}],
            "licence": "Open3D test data (MIT); SUN RGB-D terms",
        },
        "kinect_v2": {
            "root": str(samples / "esanet-samples"),
            "sensor": {
                "model": "Kinect v2",
                "sample": "esanet-samples",
                "intrinsics": "approximate (typical Kinect v2 depth camera)",
            },
            "intrinsics": {"fx": 365.0, "fy": 365.0, "cx": 255.5, "cy": 211.5},
            "depth_scale": 0.0001,
            "invalid": [65535],
            "frames": [{"rgb": "sample_rgb.png", "depth": "sample_depth.png", "view": "0000"}],
            "licence": "Apache-2.0 (ESANet)",
        },
        "arkit": {
            "root": str(samples / "promptda-arkit-example"),
            "sensor": {
                "model": "iPhone ARKit (processed dense depth)",
                "sample": "promptda-arkit-example",
                "intrinsics": "approximate (64 degrees horizontal field of view)",
            },
            "intrinsics": {"fx": 1536.0, "fy": 1536.0, "cx": 959.5, "cy": 719.5},
            "depth_scale": 0.001,
            "rgb_to_depth_size": True,
            "frames": [{"rgb": "image.jpg", "depth": "arkit_depth.png", "view": "0000"}],
            "licence": "Apache-2.0 (PromptDA)",
        },
        "sevenscenes": {
            "root": str(seven),
            "sensor": {
                "model": "Kinect v1 (7-Scenes)",
                "sample": "tsdf-fusion-7scenes",
                "registration": "colour and depth taken as registered (not stated)",
            },
            "intrinsics": {"fx": 585.0, "fy": 585.0, "cx": 320.0, "cy": 240.0},
            "depth_scale": 0.001,
            "invalid": [65535],
            "frames": [
                {
                    "rgb": f"frame-{n}.color.jpg",
                    "depth": f"frame-{n}.depth.png",
                    "pose": f"frame-{n}.pose.txt",
                    "view": n,
                }
                for n in ("000000", "000001", "000002", "000003", "000004", "000500")
            ],
            "licence": "BSD-2-Clause (tsdf-fusion); Microsoft 7-Scenes terms",
        },
    }


# Hole masks: the first frame of each dataset, NYU's inside its box; ARKit has no holes.
MASK_BOX = {"nyu": NYU_BOX}
NO_MASK = {"arkit"}


def register_d415(samples: Path, work: Path) -> None:
    """The D415 frame's depth (left-IR camera) registered to its colour camera, as uint16 mm."""
    out = work / "d415" / "0000_depth_registered.png"
    if out.exists():
        return
    src = samples / "d3roma-d415/assets_examples/0000_depth.png"
    raw = cv2.imread(str(src), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise FileNotFoundError(f"{src}: not readable")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = D415_R_COLOUR_DEPTH, D415_T_COLOUR_DEPTH
    colour = Intrinsics(**D415_COLOUR, width=640, height=360)
    z = register_depth(raw.astype(np.float32) * 0.001, D415_DEPTH, colour, T)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), np.round(z * 1000).astype(np.uint16))


def write_d415_stereo(samples: Path, out: Path) -> dict:
    """``out``: one frame in the D415's left-IR camera: ``depth_raw`` = the unit's depth,
    ``depth_gt`` = the project's stereo of its IR pair (disparity offset removed), ``rgb`` = the
    left IR image. Returns what was written (offset in px, fill rates)."""
    folder = samples / "d3roma-d415/assets_examples"
    imgs = {}
    for key in ("ir_l", "ir_r", "depth"):
        path = folder / f"0000_{key}.png"
        imgs[key] = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if imgs[key] is None:
            raise FileNotFoundError(f"{path}: not readable")
    cam_m = imgs["depth"].astype(np.float32) * 0.001
    disp = match_disparity(imgs["ir_l"], imgs["ir_r"], MatchConfig(num_disparities=128))
    fig = d415_figures(disp, cam_m)  # bench/real_stereo's offset removal, the same figures
    offset, ref = fig["offset_px"], fig["_ours_shifted_m"]
    # beyond 10 m (under 2.4 px) the matcher's disparity is noise: no reference there
    ref = np.where(ref <= 10.0, ref, 0.0).astype(np.float32)
    ir = imgs["ir_l"] if imgs["ir_l"].ndim == 2 else imgs["ir_l"][..., 0]  # stored as BGR
    ir8 = ir if ir.dtype == np.uint8 else (ir >> 8).astype(np.uint8)
    camera = CameraInfo(
        D415_DEPTH,
        np.eye(4),
        0.00025,  # 0.25 mm units: sub-millimetre, up to 16 m (the frame reaches 8.9 m)
        {
            "model": "RealSense D415",
            "sample": "d3roma-d415",
            "baseline_m": D415_BASELINE_M,
            "truth": "the project's SGBM of the unit's IR pair (a stereo measurement, not truth)",
            "disparity_offset_removed_px": round(offset, 4),
        },
    )
    writer = DatasetWriter(
        out, name="d415_stereo", domain="real", generator={"real_set": "bench/real_set.py"},
        licence="CC BY-NC 4.0 (d3roma)",
    )  # fmt: skip
    if not writer.has("d415/0000"):
        writer.add_view(
            scene="d415", view="0000", split="val",
            rgb=np.repeat(ir8[..., None], 3, axis=2), depth_raw=cam_m, depth_gt=ref,
            camera=camera,
        )  # fmt: skip
    return {
        "offset_px": round(offset, 4),
        "fill_camera": round(float((cam_m > 0).mean()), 4),
        "fill_reference": round(float((ref > 0).mean()), 4),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=Path, default=Path("../shared/realdata-samples"))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if not args.samples.is_dir():
        print(f"{args.samples}: no samples folder; nothing to build", file=sys.stderr)
        return 2
    args.samples, args.out = args.samples.resolve(), args.out.resolve()  # specs hold paths
    work = args.out / "work"
    (args.out / "specs").mkdir(parents=True, exist_ok=True)
    summary: dict = {"imported": {}, "missing": {}}
    for name, spec in specs(args.samples, work).items():
        try:
            if name == "d415":
                register_d415(args.samples, work)
            path = args.out / "specs" / f"{name}.yaml"
            path.write_text(yaml.safe_dump({"scene": name, **spec}, sort_keys=False))
            import_capture_layout("files", path, args.out / "imported" / name, name=name)
            summary["imported"][name] = len(read_manifest(args.out / "imported" / name))
        except (OSError, ValueError) as err:  # FrameError is a ValueError
            print(f"{name}: left out: {err}", file=sys.stderr)
            summary["missing"][name] = str(err)
    targets, masks = [], []
    for name in summary["imported"]:
        frames = list(iter_frames(args.out / "imported" / name))
        targets += [(name, f) for f in frames]
        if name not in NO_MASK and frames:
            holes = hole_mask(frames[0].depth_raw, MASK_BOX.get(name))
            masks.append(HoleMask(name, name, holes))
    summary["masks"] = {m.name: round(float(m.holes.mean()), 4) for m in masks}
    # 0.12: Kinect v2 (512x424, 1.21) pairs with the 4:3 sensors (1.33)
    summary["transfer"] = write_transfer_dataset(
        targets, masks, args.out / "transfer", aspect_tolerance=0.12
    )
    if "sevenscenes" in summary["imported"]:
        cfg = FusionConfig(voxel_m=0.01, depth_max_m=4.0, min_views_for_surface=2)
        fused = fuse_dataset(
            args.out / "imported" / "sevenscenes", args.out / "sevenscenes_fused", cfg
        )
        summary["sevenscenes_fused"] = {k: fused[k] for k in ("fused", "failed", "frames_written")}
    if "d415" in summary["imported"]:
        summary["d415_stereo"] = write_d415_stereo(args.samples, args.out / "d415_stereo")
    (args.out / "real_set.json").write_text(json.dumps(summary, indent=1))
    written = sum(e.get("written", False) for e in summary["transfer"])
    print(f"{args.out}: imported {summary['imported']}; {written} hole-transfer frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
