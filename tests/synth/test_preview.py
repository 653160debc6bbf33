"""synth preview: its tiles show what synth render writes for the same scenes."""

from __future__ import annotations

import numpy as np
import pytest

from realdata.config import load_config
from realdata.frames import SYNTHETIC_DEPTH_SCALE, load_frame, quantize_depth, read_manifest
from synth.preview import contact_sheet, first_view
from synth.render import SynthConfig, render_batch


@pytest.mark.blender
def test_preview_measures_the_first_view_as_the_batch_does(tmp_path):
    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml")
    render_batch(cfg, tmp_path / "batch", scenes=2, seed=5, workers=1)
    recs = {r.id: r for r in read_manifest(tmp_path / "batch")}
    for k in range(2):
        spec, passes, raw = first_view(cfg, 5, k)
        rec = recs[f"{spec.scene_id}/{spec.views[0].name}"]
        frame = load_frame(tmp_path / "batch", rec)
        np.testing.assert_array_equal(quantize_depth(raw, SYNTHETIC_DEPTH_SCALE), frame.depth_raw)
        assert (raw == 0).any() and (raw > 0).any()
    sheet = contact_sheet(cfg, 5, scenes=2, columns=2)
    h, w = passes.depth.shape
    assert sheet.shape == (2 * h + 4, 2 * (w + 4), 3)
