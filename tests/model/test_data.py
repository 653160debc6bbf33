"""Mixed-domain data: sources and splits, seeded batches, augmentation, loaders."""

from __future__ import annotations

import shutil
from collections import Counter
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from model.data import (
    AugmentConfig,
    DataConfig,
    MixedBatchSampler,
    MixedDataset,
    SourceConfig,
    arrays_to_sample,
    augment_sample,
    build_loader,
    import_nyuv2_sources,
)
from realdata.config import ConfigError, from_dict, to_dict
from realdata.frames import read_manifest, scene_objects, write_scene_json
from realdata.nyuv2 import NYUv2Config, iter_nyuv2_samples
from realdata.splits import held_out_objects, split_scenes
from realdata.toy import make_toy_dataset

CROP = (40, 56)
FULL_AUG = AugmentConfig(crop_hw=CROP, hflip=True, scale_range=(0.8, 1.25), color_jitter=0.3)


def _write_h5(path: Path, rgb: np.ndarray, depth: np.ndarray) -> None:
    """A sparse-to-dense NYU file: rgb (3, H, W) uint8, depth (H, W) float32 metres."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.create_dataset("rgb", data=rgb.transpose(2, 0, 1))
        f.create_dataset("depth", data=depth.astype(np.float32))


def _nyu_folder(root: Path) -> Path:
    """Three NYU-like frames (48 x 64, ~2.5 m, a ramp with a step): two train scenes and the
    official val."""
    rng = np.random.default_rng(7)
    ramp = 2.0 + np.linspace(0.0, 1.0, 64, dtype=np.float32)[None, :].repeat(48, 0)
    for rel in ("train/kitchen_0001/00001", "train/bedroom_0002/00002", "val/official/00003"):
        rgb = rng.integers(0, 60, (48, 64, 3)).astype(np.uint8)
        depth = ramp.copy()
        depth[24:, 32:] += rng.uniform(0.3, 0.6)  # a step, for the sparsifier's edge holes
        _write_h5(root / f"{rel}.h5", rgb, depth)
    return root


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> tuple[SourceConfig, ...]:
    base = tmp_path_factory.mktemp("mixed")
    real = make_toy_dataset(base / "real", scenes=4, views=2, w=64, h=48, seed=1)
    synth = make_toy_dataset(base / "synth", scenes=4, views=3, w=80, h=60, seed=2)
    nyu = _nyu_folder(base / "nyudepthv2")
    raw = (
        SourceConfig(str(real), domain="real", weight=0.5, val_weight=0.85),
        SourceConfig(str(synth), weight=0.2, val_weight=0.0),  # domain from its records
        SourceConfig(str(nyu), kind="nyuv2", weight=0.3, val_weight=0.15),
    )
    return import_nyuv2_sources(raw, base / "imported")


# ----------------------------------------------------------------------------- sampler


def test_sampler_draws_domains_in_the_weighted_ratios():
    domains = ["real"] * 30 + ["nyuv2"] * 50 + ["synthetic"] * 20 + ["other"] * 5
    weights = {"real": 0.5, "nyuv2": 0.3, "synthetic": 0.2}
    sampler = MixedBatchSampler(domains, weights, batch_size=100, seed=3, steps=100)
    assert len(sampler) == 100
    drawn = [domains[i] for batch in sampler for i, _ in batch]
    assert len(drawn) == 10_000
    counts = Counter(drawn)
    assert "other" not in counts  # absent from the weights: never drawn
    for d, w in weights.items():
        assert abs(counts[d] / len(drawn) - w) < 0.02, (d, counts[d])
    # Within a domain the index is uniform: every real frame turns up.
    assert {i for batch in sampler for i, _ in batch if domains[i] == "real"} == set(range(30))


def test_same_seed_and_step_give_the_same_batch_and_resume_gives_the_tail():
    domains = ["a"] * 7 + ["b"] * 5
    weights = {"a": 1.0, "b": 2.0}
    full = list(MixedBatchSampler(domains, weights, 6, seed=11, steps=10))
    again = list(MixedBatchSampler(domains, weights, 6, seed=11, steps=10))
    assert full == again
    resumed = list(MixedBatchSampler(domains, weights, 6, seed=11, start_step=4, steps=6))
    assert resumed == full[4:]
    sampler = MixedBatchSampler(domains, weights, 6, seed=11)
    assert sampler.batch(7) == full[7]
    assert list(MixedBatchSampler(domains, weights, 6, seed=12, steps=10)) != full
    assert len({seed for batch in full for _, seed in batch}) == 60  # a seed per sample


def test_rank_slices_make_up_the_single_process_batch():
    domains = ["a"] * 9 + ["b"] * 4
    weights = {"a": 1.0, "b": 1.0}
    one = list(MixedBatchSampler(domains, weights, 8, seed=5, start_step=2, steps=5))
    r0, r1 = (
        list(MixedBatchSampler(domains, weights, 8, 5, 2, 5, rank=r, world_size=2)) for r in (0, 1)
    )
    assert all(len(b) == 4 for b in r0 + r1)
    assert [a + b for a, b in zip(r0, r1, strict=True)] == one
    with pytest.raises(ValueError, match="not divisible by world_size 3"):
        MixedBatchSampler(domains, weights, 8, seed=5, world_size=3)


def test_sampler_errors_name_the_problem():
    with pytest.raises(ValueError, match="'nyuv2', which has no frames"):
        MixedBatchSampler(["real", "real"], {"real": 1.0, "nyuv2": 0.5}, 2, seed=0)
    with pytest.raises(ValueError, match="no domain has a positive weight"):
        MixedBatchSampler(["real"], {"real": 0.0}, 2, seed=0)
    with pytest.raises(ValueError, match=">= 0"):
        MixedBatchSampler(["real"], {"real": -1.0}, 2, seed=0)
    with pytest.raises(TypeError, match="endless"):
        len(MixedBatchSampler(["real"], {"real": 1.0}, 2, seed=0))


# ----------------------------------------------------------------------------- dataset


def test_mixed_dataset_labels_orders_and_weights_its_sources(sources):
    ds = MixedDataset(sources, "train")
    # Toy datasets: every 2nd scene is val; NYU: the train folder.
    assert ds.domains == ["real"] * 4 + ["synthetic"] * 6 + ["nyuv2"] * 2
    assert ds.domain_names == ["nyuv2", "real", "synthetic"]
    assert ds.source_index == [0] * 4 + [1] * 6 + [2] * 2
    assert ds.ids[:4] == sorted(ds.ids[:4]) and ds.ids[10:] == sorted(ds.ids[10:])
    assert ds.domain_weights() == {"nyuv2": 0.3, "real": 0.5, "synthetic": 0.2}
    assert ds.domain_weights("val_weight") == {"nyuv2": 0.15, "real": 0.85, "synthetic": 0.0}
    s = ds[4]
    assert s["domain_id"].dtype == torch.int64 and s["domain_id"].ndim == 0
    assert ds.domain_names[int(s["domain_id"])] == "synthetic"
    assert s["rgb"].shape == (3, 60, 80) and s["depth_gt"].shape == (1, 60, 80)
    assert {"rgb", "depth_raw", "mask", "fill", "depth_gt"} <= set(s)
    val = MixedDataset(sources, "val")
    assert val.domains == ["real"] * 4 + ["synthetic"] * 6 + ["nyuv2"]
    assert not set(val.ids[:4]) & set(ds.ids[:4])
    lazy = MixedDataset(sources, "train", cache=False)
    for i in (0, 5, 11):
        for k, v in ds[i].items():
            assert torch.equal(v, lazy[i][k]), (i, k)
    # A fused synthetic dataset can be called real; then both sources pool into one domain.
    relabelled = MixedDataset((sources[0], SourceConfig(sources[1].path, domain="real")), "train")
    assert relabelled.domain_names == ["real"]
    assert relabelled.domain_weights() == {"real": 1.5}


def test_loader_gives_the_same_batches_with_0_and_2_workers(sources):
    ds = MixedDataset(sources, "train", augment=FULL_AUG)
    sampler = MixedBatchSampler(ds.domains, ds.domain_weights(), 4, seed=2, steps=3)
    serial = list(build_loader(ds, sampler, workers=0))
    parallel = list(build_loader(ds, sampler, workers=2))
    assert len(serial) == len(parallel) == 3
    for a, b in zip(serial, parallel, strict=True):
        assert a["rgb"].shape == (4, 3, *CROP) and a["domain_id"].shape == (4,)
        assert a.keys() == b.keys()
        for k in a:
            assert torch.equal(a[k], b[k]), k
    # Samples are augmented from their own seed, whatever else is in the batch.
    (i, seed), *_ = sampler.batch(0)
    for k, v in ds[(i, seed)].items():
        assert torch.equal(v, serial[0][k][0]), k


def test_broken_frames_are_reported_and_skipped(sources, tmp_path, capsys):
    root = tmp_path / "broken"
    shutil.copytree(sources[0].path, root)
    (root / "scenes" / "scene_000" / "view_00" / "rgb.png").write_bytes(b"not a png")
    ds = MixedDataset((SourceConfig(str(root), domain="real"),), "train")
    assert len(ds) == 3 and "scene_000/view_00" not in ds.ids
    assert ds.skipped[0][0] == "scene_000/view_00"
    assert "skipping broken frame scene_000/view_00" in capsys.readouterr().err


def test_nyuv2_source_is_imported_into_the_frame_format_first(sources, tmp_path):
    nyu = sources[2]
    assert nyu.kind == "frames" and nyu.path.endswith("nyuv2_2") and nyu.domain == "nyuv2"
    assert (nyu.weight, nyu.val_weight) == (0.3, 0.15)
    train = MixedDataset((nyu,), "train")
    val = MixedDataset((nyu,), "val")
    assert train.domains == ["nyuv2", "nyuv2"] and val.domains == ["nyuv2"]
    assert train.ids == ["bedroom_0002/00002", "kitchen_0001/00001"]
    src = Path(nyu.path).parents[1] / "nyudepthv2"
    streamed = {s.id: s for s in iter_nyuv2_samples(src, NYUv2Config())}
    for i, fid in enumerate(train.ids):
        s = train[i]  # as the importer made them, to the 0.1 mm of the frame format
        np.testing.assert_allclose(s["depth_raw"][0].numpy(), streamed[fid].depth_raw, atol=6e-5)
        np.testing.assert_allclose(s["depth_gt"][0].numpy(), streamed[fid].depth_gt, atol=6e-5)
        valid = s["depth_gt"] > 0
        assert abs(float(s["depth_gt"][valid].median()) - 1.0) < 0.01  # rescaled to ~1 m
        assert 0 < float(s["mask"].mean()) < 1  # the sparsifier made holes
    lazy = MixedDataset((nyu,), "train", cache=False)
    assert torch.equal(lazy[1]["fill"], train[1]["fill"])
    # NYUv2Config reaches the importer: another median, all frames in one split by fraction.
    cfg = NYUv2Config(target_median_m=0.5, split="fraction", val_fraction=0.0)
    (half,) = import_nyuv2_sources((SourceConfig(str(src), kind="nyuv2", nyuv2=cfg),), tmp_path)
    half = MixedDataset((half,), "train")
    assert len(half) == 3
    assert abs(float(half[0]["depth_gt"][half[0]["depth_gt"] > 0].median()) - 0.5) < 0.01
    # importing again keeps what is there; MixedDataset reads frame-format datasets only
    again = import_nyuv2_sources((SourceConfig(str(src), kind="nyuv2", nyuv2=cfg),), tmp_path)
    assert again[0].path == str(tmp_path / "nyuv2_0")
    with pytest.raises(ValueError, match="must be imported into the frame format first"):
        MixedDataset((SourceConfig(str(src), kind="nyuv2"),), "train")


# ----------------------------------------------------------------------------- splits


def _objects_dataset(root: Path, objects: list[list[dict]]) -> Path:
    make_toy_dataset(root, scenes=len(objects), views=2, seed=4)
    for s, objs in enumerate(objects):
        write_scene_json(root, f"scene_{s:03d}", {"scene_id": f"scene_{s:03d}", "objects": objs})
    return root


def _family(kind: str) -> dict:
    return {"instance_id": 1, "mesh": {"kind": kind, "params": {}, "path": ""}}


def test_split_by_object_keeps_every_object_on_one_side(tmp_path):
    cad = {"instance_id": 1, "mesh": {"kind": "cad", "params": {}, "path": "cad/bracket_v2.stl"}}
    names = ["washer", "flange", "washer", "hex_nut", "box", "flange", "shaft", "box"]
    root = _objects_dataset(tmp_path / "obj", [[_family(n)] for n in names] + [[cad]])
    objects = scene_objects(root, read_manifest(root))
    assert objects["scene_008"] == ("bracket_v2",) and objects["scene_000"] == ("washer",)
    src = SourceConfig(str(root), domain="synthetic", split_by="object", val_fraction=0.3)
    train, val = MixedDataset((src,), "train"), MixedDataset((src,), "val")
    assert len(train) + len(val) == 18 and len(val) >= 0.3 * 18
    in_train = {o for i in train.ids for o in objects[i.split("/")[0]]}
    in_val = {o for i in val.ids for o in objects[i.split("/")[0]]}
    assert in_train and in_val and not in_train & in_val
    again = MixedDataset((src,), "val")
    assert again.ids == val.ids
    # Scenes of several objects: held-out objects never reach a train scene.
    many = {f"s{i}": set(np.random.default_rng(i).choice(names, 3)) for i in range(40)}
    held = held_out_objects(many, seed=1, val_fraction=0.25)
    split = split_scenes(many, "object", seed=1, val_fraction=0.25)
    assert held and split == split_scenes(many, "object", seed=1, val_fraction=0.25)
    assert sum(v == "val" for v in split.values()) >= 10
    for scene, objs in many.items():
        assert (split[scene] == "val") == bool(held & objs)


def test_split_by_scene_is_deterministic_by_seed(sources):
    scenes = [f"room_{i:03d}" for i in range(200)]
    a = split_scenes(scenes, "scene", seed=0, val_fraction=0.2)
    assert a == split_scenes(scenes, "scene", seed=0, val_fraction=0.2)
    assert a != split_scenes(scenes, "scene", seed=1, val_fraction=0.2)
    assert 0.12 < sum(v == "val" for v in a.values()) / 200 < 0.28
    src = SourceConfig(sources[1].path, split_by="scene", val_fraction=0.5, split_seed=3)
    train, val = MixedDataset((src,), "train"), MixedDataset((src,), "val")
    assert len(train) + len(val) == 12
    assert not {i.split("/")[0] for i in train.ids} & {i.split("/")[0] for i in val.ids}
    assert MixedDataset((src,), "val").ids == val.ids


def test_configs_and_splits_refuse_unknown_names(sources, tmp_path):
    with pytest.raises(ValueError, match="unknown source kind 'kitti'"):
        SourceConfig("x", kind="kitti")
    with pytest.raises(ValueError, match="unknown split_by 'random'"):
        SourceConfig("x", split_by="random")
    with pytest.raises(ValueError, match="NYU Depth v2 has none"):
        SourceConfig("x", kind="nyuv2", split_by="object")
    with pytest.raises(ValueError, match="nyuv2 options are set but kind is 'frames'"):
        SourceConfig("x", nyuv2=NYUv2Config(target_median_m=2.0))
    with pytest.raises(ValueError, match="crop_hw"):
        AugmentConfig(crop_hw=(0, 32))
    with pytest.raises(ValueError, match="workers"):
        DataConfig(workers=-1)
    with pytest.raises(ValueError, match="unknown split_by 'room'"):
        split_scenes(["a"], "room")
    with pytest.raises(ValueError, match="no frame lists its scene's objects"):
        MixedDataset((SourceConfig(sources[0].path, split_by="object"),), "train")
    ds = MixedDataset(sources[:2], "train")
    with pytest.raises(ValueError, match="'nyuv2', which has no frames"):
        MixedBatchSampler(ds.domains, {"real": 1.0, "nyuv2": 1.0}, 4, seed=0)


def test_data_config_reads_from_a_preset_mapping():
    preset = {
        "sources": [
            {"path": "captures/fused", "domain": "real", "weight": 0.5, "val_weight": 0.85},
            {"path": "nyu.mat", "kind": "nyuv2", "nyuv2": {"resize": [320, 240]}},
        ],
        "augment": {"crop_hw": [224, 304], "scale_range": [1.0, 1.5]},
        "workers": 2,
    }
    cfg = from_dict(DataConfig, preset, "data.yaml")
    assert cfg.sources[1].nyuv2.resize == (320, 240) and cfg.augment.crop_hw == (224, 304)
    assert from_dict(DataConfig, to_dict(cfg)) == cfg
    with pytest.raises(ConfigError, match="unknown key 'wieght'"):
        from_dict(DataConfig, {"sources": [{"path": "a", "wieght": 1.0}]}, "data.yaml")


# ----------------------------------------------------------------------------- augmentation

H, W = 20, 30


def _pattern() -> dict[str, torch.Tensor]:
    """Every pixel's (y, x) readable from each map: gt and raw 0.5 m + 0.1 mm * (y W + x),
    raw with holes, rgb red = 8 x, green = 12 y."""
    yy, xx = np.mgrid[0:H, 0:W]
    gt = (0.5 + (yy * W + xx) * 1e-4).astype(np.float32)
    raw = np.where((xx + yy) % 7 == 0, 0.0, gt).astype(np.float32)
    rgb = np.stack([8 * xx, 12 * yy, np.full_like(xx, 100)], -1).astype(np.uint8)
    return arrays_to_sample(rgb, raw, gt, fill="nearest")


def _where(gt: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    code = np.rint((gt[0].numpy() - 0.5) / 1e-4).astype(int)
    return np.divmod(code, W)


def test_crop_and_flip_keep_every_map_aligned():
    base = _pattern()
    cfg = AugmentConfig(crop_hw=(12, 16), hflip=True)
    flips = set()
    for seed in range(12):
        out = augment_sample(base, cfg, np.random.default_rng(seed))
        assert all(v.shape[-2:] == (12, 16) for v in out.values())
        y, x = _where(out["depth_gt"])
        flips.add(bool(x[0, 0] > x[0, -1]))
        assert np.all(np.abs(np.diff(x, axis=1)) == 1) and np.all(np.diff(y, axis=0) == 1)
        np.testing.assert_array_equal(np.rint(out["rgb"][0].numpy() * 255), 8 * x)
        np.testing.assert_array_equal(np.rint(out["rgb"][1].numpy() * 255), 12 * y)
        raw, gt, mask = out["depth_raw"], out["depth_gt"], out["mask"]
        assert torch.equal(mask, (raw > 0).float()) and torch.equal(raw[mask > 0], gt[mask > 0])
        assert torch.equal(out["fill"][mask > 0], raw[mask > 0])
        np.testing.assert_array_equal(raw[0].numpy() == 0, (x + y) % 7 == 0)
    assert flips == {True, False}
    assert torch.equal(base["depth_gt"], _pattern()["depth_gt"])  # input untouched


@pytest.mark.parametrize("s", [1.0, 0.5])
def test_a_pair_of_fills_moves_as_one_map(s):
    """A pair fill (2, H, W): both channels cropped, scaled and flipped with the depth."""
    yy, xx = np.mgrid[0:H, 0:W]
    gt = (0.5 + (yy * W + xx) * 1e-4).astype(np.float32)
    raw = np.where((xx + yy) % 7 == 0, 0.0, gt).astype(np.float32)
    rgb = np.stack([8 * xx, 12 * yy, np.full_like(xx, 100)], -1).astype(np.uint8)
    base = arrays_to_sample(rgb, raw, gt, fill="nearest|joint_bilateral")
    assert base["fill"].shape == (2, H, W)
    cfg = AugmentConfig(crop_hw=(12, 16), hflip=True, scale_range=(s, s))
    for seed in range(6):
        out = augment_sample(base, cfg, np.random.default_rng(seed))
        alone = {k: base[k] if k != "fill" else base[k][1:] for k in base}
        single = augment_sample(alone, cfg, np.random.default_rng(seed))
        assert out["fill"].shape == (2, 12, 16)
        assert torch.equal(out["fill"][1:], single["fill"])  # the second channel as alone
        m = out["mask"][0] > 0
        for c in range(2):  # measured pixels are the measurement in both fills
            assert torch.equal(out["fill"][c][m], out["depth_raw"][0][m])


@pytest.mark.parametrize("s", [0.5, 1.7])
def test_scale_divides_depth_and_never_blends_it(s):
    base = _pattern()
    cfg = AugmentConfig(hflip=False, scale_range=(s, s))
    out = augment_sample(base, cfg, np.random.default_rng(0))
    assert out["rgb"].shape == (3, round(H * s), round(W * s))
    for k in ("depth_raw", "depth_gt", "fill"):
        allowed = np.unique(base[k].numpy()) / np.float32(s)
        assert np.isin(out[k].numpy(), allowed).all(), k
    raw, gt, mask = out["depth_raw"], out["depth_gt"], out["mask"]
    assert torch.equal(mask, (raw > 0).float()) and 0 < float(mask.mean()) < 1
    assert torch.equal(raw[mask > 0], gt[mask > 0])  # one nearest-neighbour map for all depth
    assert torch.equal(out["fill"][mask > 0], raw[mask > 0])
    y, x = _where(out["depth_gt"] * s)
    red = out["rgb"][0].numpy() * 255
    assert np.abs(red - 8 * x).max() <= 12  # rgb (area/linear) stays with the depth


def test_crop_larger_than_the_frame_pads_with_zeros():
    out = augment_sample(_pattern(), AugmentConfig(crop_hw=(32, 40), hflip=False), _rng())
    gt = out["depth_gt"][0].numpy()
    rows, cols = np.nonzero(gt)
    assert gt.shape == (32, 40) and len(rows) == H * W
    assert rows.max() - rows.min() == H - 1 and cols.max() - cols.min() == W - 1
    outside = gt == 0
    assert (out["rgb"].numpy()[:, outside] == 0).all() and not out["mask"][0].numpy()[outside].any()


def test_focused_crops_hold_the_part_holes_and_stay_inside_the_frame():
    base = _pattern()
    raw = base["depth_raw"][0].numpy().copy()
    hole = np.zeros_like(raw, bool)
    hole[-4:-1, -5:-2] = True  # part holes only in the bottom-right corner
    raw[hole] = 0.0
    base["depth_raw"] = torch.from_numpy(raw)[None]
    base["parts"] = torch.from_numpy(hole.astype(np.float32))[None]
    crop = (8, 10)

    def part_holes(cfg, seed):
        out = augment_sample(base, cfg, np.random.default_rng(seed))
        assert out["depth_gt"].shape[-2:] == crop and (out["depth_gt"] > 0).all()  # no border
        return int(((out["parts"] > 0) & (out["depth_raw"] <= 0)).sum())

    focused = AugmentConfig(crop_hw=crop, hflip=True, focus_part_holes=1.0)
    uniform = AugmentConfig(crop_hw=crop, hflip=True)
    assert all(part_holes(focused, seed) > 0 for seed in range(20))
    assert sum(part_holes(uniform, seed) > 0 for seed in range(20)) < 10
    half = [part_holes(AugmentConfig(crop_hw=crop, focus_part_holes=0.5), s) for s in range(40)]
    assert 0 < sum(n > 0 for n in half) < 40
    base["parts"] = torch.zeros_like(base["parts"])  # no part holes: the uniform window
    for seed in range(5):
        a, b = (augment_sample(base, c, np.random.default_rng(seed)) for c in (focused, uniform))
        assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="focus_part_holes"):
        AugmentConfig(focus_part_holes=1.5)


def _rng() -> np.random.Generator:
    return np.random.default_rng(1)


def test_colour_jitter_changes_rgb_only():
    base = _pattern()
    out = augment_sample(base, AugmentConfig(hflip=False, color_jitter=0.4), _rng())
    assert not torch.equal(out["rgb"], base["rgb"])
    assert float(out["rgb"].min()) >= 0 and float(out["rgb"].max()) <= 1
    for k in ("depth_raw", "mask", "fill", "depth_gt"):
        assert torch.equal(out[k], base[k]), k


def test_transferred_holes_add_another_frames_holes_and_refill(sources):
    """With ``transfer_holes`` 1 every training sample keeps its own holes, gains holes it did
    not have (another frame's, moved), and its fill is made anew for them; the same seed gives
    the same sample, and 0 leaves samples as they were."""
    from model.completers import fill_depth

    src = sources[:1]
    plain = MixedDataset(src, "train", augment=AugmentConfig(hflip=False))
    moved = MixedDataset(src, "train", augment=AugmentConfig(hflip=False, transfer_holes=1.0))
    gained = 0
    for i in range(len(plain)):
        a, b = plain[(i, 7 + i)], moved[(i, 7 + i)]
        assert torch.equal(a["depth_gt"], b["depth_gt"]) and torch.equal(a["rgb"], b["rgb"])
        own = a["depth_raw"] <= 0
        assert (b["depth_raw"][own] <= 0).all()  # its own holes stay
        kept = b["depth_raw"] > 0
        assert torch.equal(b["depth_raw"][kept], a["depth_raw"][kept])  # nothing invented
        assert torch.equal(b["mask"], kept.float())
        gained += int(((b["depth_raw"] <= 0) & ~own).sum())
        rgb = (b["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        want = fill_depth("nearest", rgb, b["depth_raw"][0].numpy())
        np.testing.assert_array_equal(b["fill"][0].numpy(), want)
        for k, v in moved[(i, 7 + i)].items():
            assert torch.equal(v, b[k]), k
    assert gained > 0.01 * len(plain) * plain[0]["depth_raw"].numel()
    with pytest.raises(ValueError, match="transfer_holes"):
        AugmentConfig(transfer_holes=1.5)


def test_transferred_holes_in_place_are_another_frames_holes_mirrored_only(sources):
    """``transfer_in_place`` 1: the holes a sample gains are those of another frame of its
    source, mirrored at most (no shift), so a band at an image border stays at a border; at 0
    the samples are those of a run without the option (no extra random number drawn)."""
    src = sources[:1]
    aug = AugmentConfig(hflip=False, transfer_holes=1.0)
    ds = MixedDataset(src, "train", augment=replace(aug, transfer_in_place=1.0))
    base = MixedDataset(src, "train", augment=aug)
    zero = MixedDataset(src, "train", augment=replace(aug, transfer_in_place=0.0))
    others = [(ds.base_sample(j)["depth_raw"][0] <= 0).numpy() for j in range(len(ds))]
    gained = 0
    for i in range(len(ds)):
        own = (ds.base_sample(i)["depth_raw"][0] <= 0).numpy()
        got = (ds[(i, 5 + i)]["depth_raw"][0] <= 0).numpy()
        mirrors = [
            m[::a, ::b] | own
            for j, m in enumerate(others)
            if j != i
            for a in (1, -1)
            for b in (1, -1)
        ]
        assert any(np.array_equal(got, m) for m in mirrors), i
        assert all(torch.equal(v, zero[(i, 5 + i)][k]) for k, v in base[(i, 5 + i)].items()), i
        gained += int((got & ~own).sum())
    assert gained > 0.01 * len(ds) * own.size
    with pytest.raises(ValueError, match="transfer_in_place"):
        AugmentConfig(transfer_in_place=2.0)


def test_a_sources_own_transfer_share_overrides_the_augmentations(sources):
    """``SourceConfig.transfer_holes`` sets that source's share alone: 1.0 moves holes into
    every sample of it while the augmentation's 0 leaves the other source's samples as they
    were, and 0.0 turns them off for it under an augmentation share of 1.0."""
    from dataclasses import replace

    real, synth = sources[0], sources[1]
    aug = AugmentConfig(hflip=False)
    ds = MixedDataset([replace(real, transfer_holes=1.0), synth], "train", augment=aug)
    plain = MixedDataset([real, synth], "train", augment=aug)
    for i in range(len(ds)):
        a, b = plain[(i, 3 + i)], ds[(i, 3 + i)]
        gained = int(((b["depth_raw"] <= 0) & (a["depth_raw"] > 0)).sum())
        if ds.sources[ds._entries[i].source] is ds.sources[0]:
            assert gained > 0, i
        else:
            assert all(torch.equal(a[k], b[k]) for k in a), i
    off = MixedDataset(
        [replace(real, transfer_holes=0.0), synth],
        "train",
        augment=AugmentConfig(hflip=False, transfer_holes=1.0),
    )
    firsts = [i for i in range(len(off)) if off._entries[i].source == 0]
    for i in firsts:
        assert all(torch.equal(plain[(i, 3 + i)][k], off[(i, 3 + i)][k]) for k in plain[0]), i
    with pytest.raises(ValueError, match="transfer_holes"):
        replace(real, transfer_holes=-0.1)


def test_a_source_of_one_frame_lends_it_its_own_holes_moved(tmp_path):
    """One real frame of a camera still trains by hole transfer: its own holes, moved, land on
    measured pixels (holes with truth), and nothing measured is invented."""
    from dataclasses import replace

    from realdata.toy import make_toy_dataset

    root = make_toy_dataset(tmp_path / "one", scenes=1, views=1, seed=2, val_every=99)
    src = SourceConfig(str(root), transfer_holes=1.0)
    plain = MixedDataset([replace(src, transfer_holes=0.0)], "train")
    ds = MixedDataset([src], "train")
    assert len(ds) == 1
    a = plain[(0, 4)]
    assert (a["depth_raw"] <= 0).any()  # the frame has holes to lend
    gained = 0
    for seed in range(4):
        b = ds[(0, seed)]
        own = a["depth_raw"] <= 0
        assert (b["depth_raw"][own] <= 0).all()
        kept = b["depth_raw"] > 0
        assert torch.equal(b["depth_raw"][kept], a["depth_raw"][kept])
        gained += int(((b["depth_raw"] <= 0) & (b["depth_gt"] > 0) & ~own).sum())
    assert gained > 0
