"""bench/real_placements.py: one sensor's holes laid over another's frames at many placements."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.real_placements import placements, write_placements
from realdata.frames import iter_frames
from realdata.hole_transfer import hole_mask, transfer_holes
from realdata.toy import make_toy_dataset


def _sensor(root, model):
    for cam in (root / "scenes").glob("*/*/camera.json"):
        body = json.loads(cam.read_text())
        body["sensor"] = {"model": model}
        cam.write_text(json.dumps(body))


def test_placements_keep_the_first_as_it_lies_and_move_the_others(tmp_path):
    holes = np.zeros((20, 30), bool)
    holes[2:6, 3:12] = True
    got = placements(holes, 5, np.random.default_rng(0))
    assert len(got) == 5 and got[0] is holes
    assert all(m.shape == holes.shape and m.sum() == holes.sum() for m in got)
    assert sum(not np.array_equal(m, holes) for m in got[1:]) >= 3  # moved, not copies

    sets = tmp_path / "real"
    make_toy_dataset(sets / "imported" / "a", scenes=1, views=2, w=64, h=48, seed=1)
    make_toy_dataset(sets / "imported" / "b", scenes=1, views=1, w=64, h=48, seed=2)
    _sensor(sets / "imported" / "a", "A")
    _sensor(sets / "imported" / "b", "B")
    out = tmp_path / "placed"
    report = write_placements(sets, [("a", "b")], 4, 0, out)
    assert len(report) == 8 and all(r["written"] for r in report)  # 2 frames x 4 placements
    assert (out / "imported" / "a" / "frames.jsonl").is_file()  # linked for the scorers
    frames = {(f.record.scene, f.record.view): f for f in iter_frames(out / "transfer")}
    target = next(iter_frames(sets / "imported" / "a"))
    mask = hole_mask(next(iter_frames(sets / "imported" / "b")).depth_raw)
    key = f"{target.record.scene}__{target.record.view}"
    first = frames[(key, "holes_b_p00")]  # the mask where it lies, as bench/real_set.py lays it
    np.testing.assert_allclose(first.depth_raw, transfer_holes(target.depth_raw, mask), atol=1e-3)
    assert first.camera.sensor["model"] == "A"
    scored = [((f.depth_raw <= 0) & (f.depth_gt > 0)).sum() for f in frames.values()]
    assert len(set(scored)) > 1  # the placements score different pixels
    with pytest.raises(FileNotFoundError, match="imported/c: no frames.jsonl"):
        write_placements(sets, [("a", "c")], 2, 0, tmp_path / "x")
    with pytest.raises(ValueError, match="at least 1"):
        write_placements(sets, [("a", "b")], 0, 0, tmp_path / "y")
