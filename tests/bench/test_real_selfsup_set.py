"""bench/real_selfsup_set.py: real frames at the network's pixel scale, their own depth as truth."""

from __future__ import annotations

import numpy as np
import pytest

from bench.real_selfsup_set import write_selfsup_set
from model.data import SourceConfig
from model.data.mixed import MixedDataset
from model.inference import resize_depth_area
from realdata.frames import iter_frames
from realdata.toy import make_toy_dataset


def test_frames_are_resized_to_the_network_scale_with_their_depth_as_truth(tmp_path):
    imported = tmp_path / "imported"
    make_toy_dataset(imported / "cam", scenes=2, views=2, w=64, h=48, seed=3)
    src = {(f.record.scene, f.record.view): f for f in iter_frames(imported / "cam")}
    fx = next(iter(src.values())).camera.intrinsics.fx / 2  # half the frames' focal length
    out = tmp_path / "selfsup"
    assert write_selfsup_set(imported, ["cam"], out, fx) == 4
    assert write_selfsup_set(imported, ["cam"], out, fx) == 0  # resumed: nothing twice
    frames = list(iter_frames(out))
    assert len(frames) == 4
    for f in frames:
        assert f.record.split == "train" and f.depth_raw.shape == (24, 32)
        assert f.camera.intrinsics.fx == pytest.approx(fx)
        np.testing.assert_array_equal(f.depth_gt, f.depth_raw)
    for f in frames:  # scenes kept apart: cam__<scene>
        g = src[(f.record.scene.split("__", 1)[1], f.record.view)]
        want = resize_depth_area(g.depth_raw, (32, 24))
        np.testing.assert_allclose(f.depth_raw, want, atol=1e-3)  # uint16 mm round trip
    # trained with transfer_holes 1.0, each sample has pixels to learn: holes with truth
    ds = MixedDataset([SourceConfig(str(out), transfer_holes=1.0)], "train")
    for i in range(len(ds)):
        s = ds[(i, 5 + i)]
        assert ((s["depth_raw"] <= 0) & (s["depth_gt"] > 0)).any(), i
    with pytest.raises(FileNotFoundError, match="missing"):
        write_selfsup_set(imported, ["cam", "missing"], tmp_path / "x", fx)
    assert not (tmp_path / "x").exists()  # refused before anything was written
