"""``synth degrade``: a new dataset whose ``depth_raw`` the parametric model made from an
existing dataset's geometry, without rendering again.

Every frame of the source (its ``depth_gt``, normals, instance and material passes, the
scene's materials, lights and sensor; see :func:`synth.tune.load_target`) is degraded with
the given :class:`~synth.artifacts.parametric.ParametricConfig`; RGB, truth and passes are
copied. Frame ``i`` of the manifest uses the generator ``SeedSequence([seed, i])``. Frames
already in the output are skipped, so a killed run resumes.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np

from realdata.config import to_dict
from realdata.frames import (
    DatasetWriter,
    FrameError,
    read_dataset_meta,
    read_manifest,
)
from synth.artifacts.parametric import ParametricConfig, degrade
from synth.tune import TuneConfig, iter_target


def degrade_dataset(
    source: str | Path,
    out: str | Path,
    cfg: ParametricConfig,
    seed: int = 0,
    name: str = "",
) -> int:
    """Write the re-degraded copy of ``source`` to ``out``; returns the frames written."""
    source, out = Path(source), Path(out)
    meta = read_dataset_meta(source)
    generator = {
        "degraded_from": str(source),
        "seed": seed,
        "parametric": to_dict(cfg),
        "source_generator": meta.get("generator", {}),
    }
    if (out / "dataset.json").exists():
        old = read_dataset_meta(out).get("generator", {})
        if (old.get("seed"), old.get("parametric")) != (seed, generator["parametric"]):
            raise FrameError(
                out / "dataset.json",
                "made with another seed or parametric config; resuming into it would mix "
                "frames: use the same ones or a new --out",
            )
    writer = DatasetWriter(
        out,
        name=name or f"{meta.get('name', 'dataset')}-parametric",
        domain=meta.get("domain", "synthetic"),
        generator=generator,
        licence=meta.get("licence", "unspecified"),
    )
    recs = read_manifest(source)
    order = {r.id: i for i, r in enumerate(recs)}
    todo = [r for r in recs if not writer.has(r.id)]
    written = 0
    for rec, f, t in iter_target(source, TuneConfig(max_frames=0), todo):
        rng = np.random.default_rng(np.random.SeedSequence([seed, order[rec.id]]))
        depth_raw = degrade(t.passes, t.sensor, cfg, rng)
        sensor = dict(f.camera.sensor, artifacts="parametric")
        sensor.pop("ir_intrinsics", None)
        camera = dataclasses.replace(f.camera, sensor=sensor)
        scene_json = source / "scenes" / rec.scene / "scene.json"
        if scene_json.exists():
            dst = out / "scenes" / rec.scene / "scene.json"
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(scene_json, dst)
        writer.add_view(
            scene=rec.scene,
            view=rec.view,
            split=rec.split,
            domain=rec.domain,
            rgb=f.rgb,
            depth_raw=depth_raw,
            depth_gt=f.depth_gt,
            camera=camera,
            extras=dict(f.extras),
            labels=rec.labels,
        )
        written += 1
    return written
