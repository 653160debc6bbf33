"""Rendering a SceneSpec's views with Cycles into multilayer EXRs, and reading them back in the
project's conventions (depth along the optical axis in metres, OpenCV-axis normals, sRGB)."""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import numpy as np
import OpenEXR

from realdata.camera import pixel_rays
from synth._bpy import import_bpy
from synth.blender.config import CLIP_END, BlenderConfig, ViewPasses
from synth.blender.scene import build_scene, set_camera
from synth.scenes import (
    SceneSpec,
    ViewSpec,
)


def render_scene(spec: SceneSpec, cfg: BlenderConfig, workdir: Path) -> dict[str, ViewPasses]:
    """Render every view of ``spec``; returns view name -> passes.

    The per-view EXR files are written to ``workdir`` (created if missing) and left there.
    """
    with quiet_stdout():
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
        out[view.name] = read_passes(path, view)
    return out


def linear_to_srgb8(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) linear RGB -> uint8 sRGB (IEC 61966-2-1 transfer function, clipped to [0, 1])."""
    c = np.clip(np.nan_to_num(rgb.astype(np.float64), nan=0.0), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


@contextlib.contextmanager
def quiet_stdout():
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


def read_passes(path: Path, view: ViewSpec) -> ViewPasses:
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
