"""``synth preview``: a contact sheet of random scenes, to judge realism at a glance.

Each tile is the first view of one scene: its RGB render above the measured depth that the
configured artifact model makes of it (holes black), captioned with the table and the parts.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import cv2
import numpy as np

from realdata.colormap import colorize
from realdata.frames import write_png
from synth.artifacts import GeometryPasses
from synth.blender import render_scene
from synth.render import SynthConfig, artifact_rng, material_maps
from synth.sampler import sample_scene


def _depth_tile(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return colorize(depth, lo, hi)


def _caption(img: np.ndarray, text: str, y: int) -> None:
    cv2.putText(img, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 2, cv2.LINE_AA)
    cv2.putText(img, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1, cv2.LINE_AA)


def first_view(cfg: SynthConfig, seed: int, k: int):
    """Scene ``k`` of the batch ``seed``: ``(spec, passes, depth_raw)`` of its first view, the
    measured depth (H, W) float32 metres made by the configured artifact model with the draw
    ``synth render`` makes for that view."""
    spec = sample_scene(cfg.scene, seed, k)
    one_view = dataclasses.replace(spec, views=spec.views[:1])
    with tempfile.TemporaryDirectory() as tmp:
        p = render_scene(one_view, cfg.render, Path(tmp))[spec.views[0].name]
    _, metallic, rough = material_maps(spec, p)
    geo = GeometryPasses(p.depth, p.normals, p.instance, metallic, rough)
    model = cfg.artifacts.setup(one_view, camera=cfg.scene.sensor, threads=cfg.render.threads)
    try:
        raw = model.degrade(0, geo, artifact_rng(seed, k, 0)).depth_raw
    finally:
        model.close()
    return spec, p, raw


def contact_sheet(cfg: SynthConfig, seed: int, scenes: int = 16, columns: int = 4) -> np.ndarray:
    """(rows * 2H, columns * W, 3) uint8 sheet of the first view of ``scenes`` scenes."""
    tiles = []
    for k in range(scenes):
        spec, p, raw = first_view(cfg, seed, k)
        valid = p.depth > 0
        lo, hi = np.percentile(p.depth[valid], [1, 99]) if valid.any() else (0.0, 1.0)
        rgb = np.ascontiguousarray(p.rgb)
        parts = ", ".join(sorted({f"{o.mesh.kind}/{o.material.name}" for o in spec.objects}))
        _caption(rgb, f"{spec.scene_id} table={spec.table.material.name}", 12)
        _caption(rgb, parts[:70], rgb.shape[0] - 6)
        depth = _depth_tile(raw, lo, hi)
        _caption(depth, f"measured depth, {(raw > 0).mean():.0%} valid", 12)
        tiles.append(np.concatenate([rgb, depth], axis=0))
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * (h + 4), columns * (w + 4), 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * (h + 4) : r * (h + 4) + h, c * (w + 4) : c * (w + 4) + w] = tile
    return sheet


def write_contact_sheet(cfg: SynthConfig, out: str | Path, seed: int, scenes: int = 16) -> Path:
    """Render the contact sheet and write it as PNG to ``out``."""
    out = Path(out)
    write_png(out, contact_sheet(cfg, seed, scenes))
    return out
