"""synth tune: statistics, identifiability of known parameters, the CLI, synth degrade."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from realdata.camera import CameraInfo
from realdata.config import load_config
from realdata.frames import (
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    read_manifest,
    write_frame_files,
    write_scene_json,
)
from synth.artifact_stats import ArtifactStats, StatsConfig, distance, frame_bins
from synth.artifacts import GeometryPasses
from synth.artifacts.parametric import ParametricConfig, degrade
from synth.cli import main as synth_main
from synth.render import SynthConfig, surface_maps
from synth.tune import TuneConfig, load_target, simulated_summary, target_summary, tune


def test_statistics_count_holes_per_bin_and_error_quantiles(artifact_scenes):
    g, _ = artifact_scenes.passes(artifact_scenes.scene(0))
    cfg = StatsConfig(min_count=1)
    measured = g.depth.copy()
    measured[:, :80] = 0.0  # the left half is a hole
    measured[:, 80:] += 0.002 * g.depth[:, 80:] ** 2  # +2 mm/m^2 on the right half
    st = ArtifactStats(cfg)
    bins = frame_bins(g.depth, g.normals, None, artifact_scenes.intr, cfg)
    st.add(measured, bins)
    s = st.summary()
    valid = g.depth > 0
    assert s["hole_rate"]["material"]["0"] == pytest.approx(valid[:, :80].sum() / valid.sum())
    for q in s["error_q"].values():
        assert q == pytest.approx([2.0] * 5, abs=1e-3)
    assert distance(s, s, cfg)["total"] == 0.0
    other = ArtifactStats(cfg)
    other.add(g.depth, bins)  # no holes, no error
    d = distance(other.summary(), s, cfg)
    assert d["holes"] > 0.2 and d["errors"] == pytest.approx(2.0 / cfg.error_scale_mm_per_m2)


@pytest.fixture
def target_dataset(tmp_path, artifact_scenes):
    """(root, true params): 2 scenes x 3 views degraded with known parameters."""
    from synth.artifacts.models import sensor_view
    from synth.ir_render import raycast_passes

    truth = dataclasses.replace(
        ParametricConfig(), edge_band_px=3.0, disparity_noise_px=0.2, smooth_metal_dropout=0.6
    )
    root = tmp_path / "target"
    writer = DatasetWriter(root, name="target", domain="synthetic", generator={"seed": 123})
    k = 0
    for s in range(2):
        spec = artifact_scenes.scene(s, views=3)
        write_scene_json(root, spec.scene_id, spec.to_dict())
        for vi, view in enumerate(spec.views):
            T = np.asarray(view.T_world_cam)
            depth, normals, instance = raycast_passes(spec, T, view.intrinsics)
            mat, metallic, rough = surface_maps(spec, instance, depth)
            g = GeometryPasses(depth, normals, instance, metallic, rough)
            raw = degrade(g, sensor_view(spec, vi), truth, np.random.default_rng([123, k]))
            k += 1
            cam = CameraInfo(view.intrinsics, T, SYNTHETIC_DEPTH_SCALE, {"model": "d415"})
            writer.add(
                [
                    write_frame_files(
                        root,
                        scene=spec.scene_id,
                        view=view.name,
                        split="train",
                        domain="synthetic",
                        rgb=np.zeros((*depth.shape, 3), np.uint8),
                        depth_raw=raw,
                        depth_gt=depth,
                        camera=cam,
                        extras={"normals": normals, "instance": instance, "material": mat},
                    )
                ]
            )
    return root, truth


TUNED = ("edge_band_px", "disparity_noise_px", "smooth_metal_dropout")


def test_known_parameters_are_recovered(target_dataset):
    root, truth = target_dataset
    cfg = TuneConfig(params=TUNED, seed=0, maxiter=12, popsize=6, stats=StatsConfig(min_count=50))
    frames = load_target(root, cfg)
    assert len(frames) == 6
    record = tune(frames, ParametricConfig(), cfg)
    got = record["tuned"]
    # Tolerances: 0.5 px of band, 20% of the noise, 0.15 of the dropout probability.
    assert got.edge_band_px == pytest.approx(truth.edge_band_px, abs=0.5)
    assert got.disparity_noise_px == pytest.approx(truth.disparity_noise_px, rel=0.2)
    assert got.smooth_metal_dropout == pytest.approx(truth.smooth_metal_dropout, abs=0.15)
    assert record["distance_after"]["total"] < 0.5 * record["distance_before"]["total"]


def test_synth_tune_cli_writes_a_usable_config_and_a_report(target_dataset, tmp_path, capsys):
    root, _ = target_dataset
    out = tmp_path / "tuned" / "tuned.yaml"
    rc = synth_main(
        [
            "tune",
            "--target",
            str(root),
            "--config",
            "configs/synth/tiny.yaml",
            "--out",
            str(out),
            "--tune-set",
            "maxiter=2",
            "popsize=2",
            "params=[edge_band_px,disparity_noise_px]",
        ]
    )
    assert rc == 0
    cfg = load_config(SynthConfig, out)  # usable as --config
    assert cfg.artifacts.model == "parametric"
    report = json.loads((out.parent / "tuned_report.json").read_text())
    assert report["distance_after"]["total"] <= report["distance_before"]["total"]
    assert cfg.artifacts.parametric.edge_band_px == report["params"]["edge_band_px"]["after"]
    assert (out.parent / "tuned_stats.png").stat().st_size > 1000
    assert "| total |" in (out.parent / "tuned_report.md").read_text()
    rc = synth_main(
        ["tune", "--target", str(root), "--out", str(out), "--tune-set", "params=[no_such_param]"]
    )
    assert rc == 2 and "no_such_param" in capsys.readouterr().err


def test_synth_degrade_remakes_depth_raw_on_the_same_geometry(target_dataset, tmp_path):
    root, truth = target_dataset
    out = tmp_path / "redo"
    # The target's own parameters and seed.
    same = [
        "degrade",
        "--source",
        str(root),
        "--out",
        str(out),
        "--seed",
        "123",
        "--set",
        "artifacts.parametric.edge_band_px=3.0",
        "artifacts.parametric.disparity_noise_px=0.2",
        "artifacts.parametric.smooth_metal_dropout=0.6",
    ]
    rc = synth_main(same)
    assert rc == 0
    assert [r.id for r in read_manifest(out)] == [r.id for r in read_manifest(root)]
    # The same parameters and generators as the target: the same statistics, up to the
    # quantisation of the stored truth and normals; other parameters are far off.
    a = target_summary(load_target(root, TuneConfig()), StatsConfig())
    b = target_summary(load_target(out, TuneConfig()), StatsConfig())
    assert distance(b, a, StatsConfig())["total"] < 0.01
    frames = load_target(root, TuneConfig())
    default = simulated_summary(frames, ParametricConfig(), StatsConfig(), 123)
    assert distance(default, a, StatsConfig())["total"] > 0.1
    # A rerun with the same settings skips what is there; other settings are refused.
    assert synth_main(same) == 0
    assert len(read_manifest(out)) == 6
    assert synth_main(["degrade", "--source", str(root), "--out", str(out)]) == 2


def test_tune_preset_loads():
    cfg = load_config(TuneConfig, "configs/tune/default.yaml")
    assert cfg == TuneConfig()


def _as_capture(src, out, with_mask: bool):
    """The target's frames as a real capture: no scene.json, no passes; optionally a material
    mask (parts = id 1) with its legend."""
    from realdata.frames import iter_frames

    writer = DatasetWriter(out, name="capture", domain="real", generator={})
    for f in iter_frames(src, extras=("instance",)):
        extras = {"material": (f.extras["instance"] > 0).astype(np.uint16)} if with_mask else None
        truth = f.depth_gt.copy()
        truth[f.extras["instance"] == 1] = 0  # fusion lost one part: no truth there
        rec = write_frame_files(
            out, scene=f.record.scene, view=f.record.view, split="val", domain="real",
            rgb=f.rgb, depth_raw=f.depth_raw, depth_gt=truth, camera=f.camera, extras=extras,
        )  # fmt: skip
        writer.add([rec])
    if with_mask:
        (out / "materials.json").write_text(json.dumps({"1": {"metallic": 1.0, "roughness": 0.1}}))
    return out


def test_real_capture_without_masks_keeps_metal_parameters_at_their_priors(
    target_dataset, tmp_path
):
    root, _ = target_dataset
    params = ("edge_band_px", "smooth_metal_dropout", "dent_weight")
    cfg = TuneConfig(params=params, maxiter=1, popsize=2, stats=StatsConfig(min_count=50))
    bare = load_target(_as_capture(root, tmp_path / "bare", False), cfg)
    assert all((f.passes.metallic == 0).all() for f in bare)
    start = ParametricConfig()
    record = tune(bare, start, cfg)
    assert set(record["unidentified"]) == {"smooth_metal_dropout", "dent_weight"}
    assert set(record["params"]) == {"edge_band_px"}
    assert record["tuned"].smooth_metal_dropout == start.smooth_metal_dropout
    masked = load_target(_as_capture(root, tmp_path / "masked", True), cfg)
    assert any((f.passes.metallic == 1.0).any() for f in masked)  # from materials.json
    assert tune(masked, start, cfg)["unidentified"] == {}
    with pytest.raises(ValueError, match="no metal pixels"):
        tune(bare, start, dataclasses.replace(cfg, params=("dent_weight",)))


def test_material_hole_rates_count_mask_pixels_without_truth(artifact_scenes):
    g, _ = artifact_scenes.passes(artifact_scenes.scene(0))
    truth = g.depth.copy()
    mask = np.zeros(truth.shape, np.uint16)
    mask[10:30, 10:30] = 1
    truth[10:20, 10:30] = 0  # half the part has no fused truth; the sensor lost it too
    measured = truth.copy()
    part = mask == 1
    with_missing = (part & (measured <= 0)).sum() / part.sum()  # about half
    assert with_missing >= 0.5
    for count, rate in ((True, with_missing), (False, 0.0)):
        cfg = StatsConfig(min_count=1, count_missing_truth=count)
        st = ArtifactStats(cfg)
        st.add(measured, frame_bins(truth, g.normals, mask, artifact_scenes.intr, cfg))
        assert st.summary()["hole_rate"]["material"]["1"] == pytest.approx(rate)
