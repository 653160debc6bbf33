"""Online re-degradation: a fresh depth_raw per training sample, from a real tiny render."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from model.completers import fill_depth
from model.data import AugmentConfig, MixedBatchSampler, MixedDataset, SourceConfig
from realdata.config import load_config
from realdata.frames import read_manifest
from synth.render import SynthConfig, render_batch


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Two scenes x 4 views of the tiny config (64x36), rendered with real bpy."""
    out = tmp_path_factory.mktemp("tiny")
    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml", ["val_fraction=0.0"])
    render_batch(cfg, out, scenes=2, seed=0, workers=0)
    return out


@pytest.mark.blender
def test_each_sample_seed_draws_its_own_measurement_and_the_same_again(rendered):
    src = SourceConfig(path=str(rendered), redegrade=True)
    ds = MixedDataset([src], "train", fill="nearest", augment=None)
    stored = MixedDataset([SourceConfig(path=str(rendered))], "train", fill="nearest")
    assert len(ds) == 8 and ds.static_frames == 0
    a, a2, b = ds[(0, 11)], ds[(0, 11)], ds[(0, 12)]
    torch.testing.assert_close(a["depth_raw"], a2["depth_raw"], rtol=0, atol=0)
    assert not torch.equal(a["depth_raw"], b["depth_raw"])
    assert not torch.equal(a["depth_raw"], stored[0]["depth_raw"])
    # the truth, RGB and parts stay; the mask and the fill follow the new measurement
    for k in ("depth_gt", "rgb", "parts"):
        torch.testing.assert_close(a[k], stored[0][k], rtol=0, atol=0)
    torch.testing.assert_close(a["mask"], (a["depth_raw"] > 0).float())
    rgb = (a["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    want = fill_depth("nearest", rgb, a["depth_raw"][0].numpy())
    np.testing.assert_array_equal(a["fill"][0].numpy(), want)
    # integer keys (validation) give the stored frame
    torch.testing.assert_close(ds[0]["depth_raw"], stored[0]["depth_raw"], rtol=0, atol=0)
    # the holes are those of the sensor model: same statistics, other pixels
    fa, fs = (a["depth_raw"] == 0).float().mean(), (stored[0]["depth_raw"] == 0).float().mean()
    assert abs(float(fa - fs)) < 0.15


@pytest.mark.blender
def test_batches_repeat_exactly_with_augmentation_and_loader_workers(rendered):
    src = SourceConfig(path=str(rendered), redegrade=True)
    aug = AugmentConfig(crop_hw=(32, 48), hflip=True, scale_range=(0.9, 1.1))
    ds = MixedDataset([src], "train", fill="joint_bilateral", augment=aug)
    sampler = MixedBatchSampler(ds.domains, ds.domain_weights(), 2, seed=3, steps=2)
    inline = [[ds[k] for k in sampler.batch(s)] for s in range(2)]
    from model.data import build_loader

    batches = list(build_loader(ds, sampler, workers=1))
    for step, batch in enumerate(batches):
        for j, sample in enumerate(inline[step]):
            for k in ("depth_raw", "fill", "depth_gt", "mask", "parts"):
                torch.testing.assert_close(batch[k][j], sample[k], rtol=0, atol=0)


@pytest.mark.blender
def test_physically_simulated_frames_keep_their_measurement(rendered, tmp_path):
    # mark one view as made by the active-stereo simulator
    rec = read_manifest(rendered)[0]
    cam_path = rendered / rec.paths["camera"]
    original = cam_path.read_text()
    cam = json.loads(original)
    cam["sensor"]["artifacts"] = "active_stereo"
    try:
        cam_path.write_text(json.dumps(cam))
        ds = MixedDataset([SourceConfig(path=str(rendered), redegrade=True)], "train")
        i = ds.ids.index(rec.id)
        assert ds.static_frames == 1 and not ds.redegradable(i)
        torch.testing.assert_close(ds[(i, 5)]["depth_raw"], ds[i]["depth_raw"], rtol=0, atol=0)
    finally:
        cam_path.write_text(original)


def test_redegrade_needs_frames_and_its_flag():
    with pytest.raises(ValueError, match="redegrade needs rendered frames"):
        SourceConfig(path="x", kind="nyuv2", redegrade=True)
    with pytest.raises(ValueError, match="redegrade is false"):
        SourceConfig(path="x", redegrade_config="tuned.yaml")


def test_redegrade_config_takes_synth_tunes_output_or_bare_parameters(tmp_path):
    """``redegrade_config`` reads what ``synth tune`` writes (a render config whose
    ``artifacts.parametric`` holds the fit) as well as a file of the parameters alone."""
    import yaml

    from synth.online import parametric_config

    tuned = tmp_path / "tuned.yaml"
    tuned.write_text(
        yaml.safe_dump(
            {
                "name": "pile",
                "scene": {"rig": {"views": 4}},
                "artifacts": {"model": "parametric", "parametric": {"edge_band_px": 0.25}},
            }
        )
    )
    assert parametric_config(tmp_path, str(tuned)).edge_band_px == 0.25
    bare = tmp_path / "bare.yaml"
    bare.write_text("dropout_blob_px: 3.5\n")
    assert parametric_config(tmp_path, str(bare)).dropout_blob_px == 3.5
    bad = tmp_path / "bad.yaml"
    bad.write_text("artifacts: {parametric: {no_such_key: 1}}\n")
    with pytest.raises(ValueError, match=r"bad.yaml \(artifacts.parametric\).*no_such_key"):
        parametric_config(tmp_path, str(bad))
