"""bench/real.py and bench/real_paths.py end to end on a toy set and a tiny network."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from bench import real, real_paths
from model.inference import NetworkCompleter
from model.network import DepthCompletionNet, ModelConfig
from realdata.config import to_dict
from realdata.toy import make_toy_dataset

PAIR_INPUTS = ("rgb", "depth", "mask", "spread")


def _tiny_checkpoint(path, train_width):
    torch.manual_seed(0)
    cfg = ModelConfig(width=0.25)
    net = DepthCompletionNet(cfg)
    torch.nn.init.normal_(net.head.weight, std=1e-3)  # a correction that is not zero
    ckpt = {
        "model": net.state_dict(),
        "model_config": to_dict(cfg),
        "pixel_scale": {"width": train_width, "fx": None},
    }
    torch.save(ckpt, path)
    return path


def test_real_bench_scores_every_method_and_network_path(tmp_path, monkeypatch):
    sets = tmp_path / "sets"
    make_toy_dataset(sets / "transfer", scenes=2, views=1, w=64, h=48)
    ckpt = _tiny_checkpoint(tmp_path / "net.pt", train_width=32)  # runs at half the size
    out = tmp_path / "out"
    monkeypatch.setattr(real, "TIMED_SIZE", (64, 48))  # the toy frames timed warm
    assert real.main(["--sets", str(sets), "--checkpoint", str(ckpt), "--out", str(out)]) == 0
    rows = json.loads((out / "real.json").read_text())
    assert all(r["seconds"] > 0 and r["first_seconds"] > 0 for r in rows)
    table = (out / "real.md").read_text().split("## Time for a 1280x720 frame")[1]
    assert "| first call (s) |" in table and "| joint_bilateral |" in table
    methods = {r["method"] for r in rows}
    assert methods == {*real.CLASSICAL, *real.NETWORK_PATHS, real.FILL_PATH}
    assert {"sensor", "frame", "region", "method", "mae_mm"} <= set(rows[0])
    assert all(np.isfinite(r["mae_mm"]) and r["pixels"] > 0 for r in rows)
    by = {(r["frame"], r["method"]): r["mae_mm"] for r in rows}
    frame = rows[0]["frame"]
    # the four paths are four different answers (area vs nearest, native fill or not)
    assert len({round(by[(frame, m)], 6) for m in real.NETWORK_PATHS}) == 4
    assert "network / best classical" in (out / "real.md").read_text()
    # the fill through the network's path: not the network (its correction is not zero), and
    # not its fill (nearest) at the frame's own resolution (it went to half the size and back)
    fill_path = by[(frame, real.FILL_PATH)]
    assert fill_path != by[(frame, real.NETWORK)] and fill_path != by[(frame, "nearest")]

    paths_out = tmp_path / "paths"
    argv = ["--sets", str(sets), "--checkpoints", str(ckpt), str(ckpt), "--out", str(paths_out)]
    assert real_paths.main(argv) == 0
    got = json.loads((paths_out / "real_paths.json").read_text())["rows"]
    pooled = real.pooled([r for r in rows if r["method"] == real.NETWORK])
    mine = [r for r in got if r["method"] == real.NETWORK]
    assert len(mine) == 1  # the same checkpoint twice: one key
    np.testing.assert_allclose(mine[0]["mae_mm"], next(iter(pooled.values())), rtol=1e-4)


def test_fill_means_bench_scores_each_fill_and_the_means_match_them(tmp_path):
    from bench import real_fill_means

    sets = tmp_path / "sets"
    make_toy_dataset(sets / "transfer", scenes=2, views=1, w=64, h=48)
    out = tmp_path / "out"
    assert real_fill_means.main(["--sets", str(sets), "--out", str(out)]) == 0
    rows = json.loads((out / "real_fill_means.json").read_text())["rows"]
    mae = {r["method"]: r["mae_mm"] for r in rows}
    assert set(mae) == set(real_fill_means.METHODS)
    assert all(np.isfinite(v) and v > 0 for v in mae.values())
    # the pooled MAE of a mean is at most the mean of its parts' (triangle inequality)
    nn, jb = mae["nearest"], mae["joint_bilateral"]
    assert mae["nearest+joint_bilateral"] <= 0.5 * (nn + jb) + 1e-6
    assert "Rows at or below the best single fill" in (out / "real_fill_means.md").read_text()


def test_base_bench_splits_a_choice_into_its_base_and_correction(tmp_path):
    import pytest

    from bench import real_base

    sets = tmp_path / "sets"
    make_toy_dataset(sets / "transfer", scenes=2, views=1, w=64, h=48)
    torch.manual_seed(0)
    cfg = ModelConfig(width=0.25, fill="nearest|telea|joint_bilateral", inputs=PAIR_INPUTS)
    net = DepthCompletionNet(cfg)
    with torch.no_grad():
        net.head.bias[0] = 2.0  # a correction of +2 cm everywhere
        net.head.bias[1] = 40.0  # the choice: telea
    ckpt = tmp_path / "choice.pt"
    torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, ckpt)
    out = tmp_path / "out"
    assert real_base.main(["--sets", str(sets), "--checkpoint", str(ckpt), "--out", str(out)]) == 0
    rows = json.loads((out / "real_base.json").read_text())["rows"]
    mae = {r["method"]: r["mae_mm"] for r in rows}
    fills = ["scaled_nearest", "scaled_telea", "scaled_joint_bilateral"]
    assert set(mae) == {"network", "base", *fills, "scaled_mean", "scaled_oracle"}
    assert mae["scaled_telea"] != pytest.approx(mae["scaled_nearest"], rel=1e-2)
    assert mae["base"] == pytest.approx(mae["scaled_telea"], rel=1e-3)  # it chose telea
    assert mae["network"] != pytest.approx(mae["base"], rel=1e-3)  # the correction counts
    assert mae["scaled_oracle"] <= min(mae[f] for f in fills)
    assert "`base`: the network with its correction zeroed" in (out / "real_base.md").read_text()
    # the distance bins split the same pixels: their counts and pooled errors add up
    body = json.loads((out / "real_base.json").read_text())
    for r in rows:
        parts = [
            b
            for b in body["by_distance"]
            if (b["sensor"], b["method"]) == (r["sensor"], r["method"])
        ]
        assert len(parts) >= 2  # holes of a toy frame reach past 2 px at half the size
        assert sum(b["pixels"] for b in parts) == r["pixels"]
        pooled = sum(b["mae_mm"] * b["pixels"] for b in parts) / r["pixels"]
        assert pooled == pytest.approx(r["mae_mm"], rel=1e-6)
    # each scored pixel has one closest fill: the shares of the three fills add up to its count
    closest = sum(
        b["oracle_share"] * b["pixels"] for b in body["by_distance"] if b["method"] in fills
    )
    assert closest == pytest.approx(rows[0]["pixels"], rel=1e-6)
    assert "## By distance to the nearest measured pixel" in (out / "real_base.md").read_text()
    torch.save(
        {
            "model": DepthCompletionNet(ModelConfig(width=0.25)).state_dict(),
            "model_config": to_dict(ModelConfig(width=0.25)),
        },
        tmp_path / "one.pt",
    )
    with pytest.raises(ValueError, match=r"one\.pt: needs a residual network with a choice"):
        real_base.main(["--sets", str(sets), "--checkpoint", str(tmp_path / "one.pt")])


def _with_sensor(root, models):
    """Give the frames of toy dataset ``root`` a sensor model, scene by scene (``models[i]``
    for scene i), as real importers write it."""
    for scene_dir in sorted((root / "scenes").iterdir()):
        i = int(scene_dir.name.split("_")[-1])
        for cam in scene_dir.glob("*/camera.json"):
            body = json.loads(cam.read_text())
            body["sensor"] = {"model": models[i]}
            cam.write_text(json.dumps(body))


def _two_sensor_sets(tmp_path):
    """A transfer set of sensors A and B, their imported datasets ``a`` and ``b``, and a tiny
    checkpoint trained at half the frames' width."""
    sets = tmp_path / "sets"
    make_toy_dataset(sets / "transfer", scenes=2, views=1, w=64, h=48)
    _with_sensor(sets / "transfer", ["A", "B"])
    for name, model in [("a", "A"), ("b", "B")]:
        make_toy_dataset(sets / "imported" / name, scenes=1, views=1, w=64, h=48)
        _with_sensor(sets / "imported" / name, [model])
    return sets, _tiny_checkpoint(tmp_path / "net.pt", train_width=32)


def test_real_bench_scores_a_tuned_network_on_its_own_sensor_only(tmp_path):
    sets, ckpt = _two_sensor_sets(tmp_path)
    other = tmp_path / "other.pt"
    c = torch.load(ckpt, weights_only=False)
    c["model"] = {k: v + 0.01 if v.is_floating_point() else v for k, v in c["model"].items()}
    torch.save(c, other)  # another network: its rows must differ from the shipped one's
    out = tmp_path / "out"
    argv = ["--sets", str(sets), "--checkpoint", str(ckpt), "--out", str(out)]
    # the shipped network with its one fill (nearest) made at full size: its native fill path
    nn = ["--tuned", "own_nn", "native_fill=nearest", f"a={ckpt}"]
    assert real.main([*argv, "--tuned", "own", f"a={other}", *nn]) == 0
    rows = json.loads((out / "real.json").read_text())
    own = [r for r in rows if r["method"] == "own"]
    own_nn = {r["frame"]: r["mae_mm"] for r in rows if r["method"] == "own_nn"}
    assert set(own_nn) == {r["frame"] for r in own}
    assert own and {r["sensor"] for r in own} == {"A"}  # B has no tuned network
    assert {r["checkpoint"] for r in own} == {str(other)}
    want = NetworkCompleter(other, "cpu", keep_valid=True)
    for r in own:
        _, f, mask, _ = next(x for x in real.scored_frames(sets) if x[1].record.id == r["frame"])
        err = np.abs(want.complete(f.rgb, f.depth_raw, f.camera)[mask] - f.depth_gt[mask])
        np.testing.assert_allclose(r["mae_mm"], err.mean() * 1000, rtol=1e-5)
        shipped = next(x for x in rows if x["frame"] == r["frame"] and x["method"] == "network")
        assert shipped["mae_mm"] != r["mae_mm"]
        mine = {x["method"]: x["mae_mm"] for x in rows if x["frame"] == r["frame"]}
        np.testing.assert_allclose(own_nn[r["frame"]], mine["network_native_fill"], rtol=1e-5)
        assert own_nn[r["frame"]] != mine["network"]
    q = real.pooled([r for r in rows if r["set"] == "transfer"])
    best = min(q[("A", m)] for m in real.CLASSICAL)
    md = (out / "real.md").read_text().split("## Networks tuned to each sensor")[1]
    k = int(q[("A", "own")] <= best)
    assert f"`own`: at or below the best classical on {k} of 1 rows" in md
    assert "| transfer | B |" not in md
    meta = json.loads((out / "real_meta.json").read_text())
    assert meta["tuned"] == {"own": {"a": str(other)}, "own_nn": {"a": str(ckpt)}}
    assert meta["tuned_options"] == {"own_nn": {"native_fill": "nearest"}}
    for bad, match in [(["network", f"a={other}"], "a new method name"), (["own"], "no DATASET")]:
        with pytest.raises(ValueError, match=match):
            real.main([*argv, "--tuned", *bad])
    with pytest.raises(ValueError, match="--tuned own: 'a' given twice"):
        real.main([*argv, "--tuned", "own", f"a={other}", f"a={ckpt}"])


def test_loso_bench_scores_each_sensor_by_its_own_checkpoint_only(tmp_path, capsys):
    import pytest

    from bench import real_loso

    sets, ckpt = _two_sensor_sets(tmp_path)
    out = tmp_path / "out"
    argv = ["--sets", str(sets), "--checkpoints", f"a={ckpt}", "--out", str(out)]
    assert real_loso.main(argv) == 0
    assert "B: no checkpoint holds it out; left out" in capsys.readouterr().err
    rows = json.loads((out / "real_loso.json").read_text())["rows"]
    assert {(r["sensor"], r["held_out"]) for r in rows} == {("A", "a")}  # B left out
    assert {r["method"] for r in rows} == {*real.CLASSICAL, real.NETWORK}
    # the same frame and checkpoint as bench/real.py's network on sensor A
    full = tmp_path / "full"
    assert real.main(["--sets", str(sets), "--checkpoint", str(ckpt), "--out", str(full)]) == 0
    ref = [
        r
        for r in json.loads((full / "real.json").read_text())
        if r["method"] == real.NETWORK and r["sensor"] == "A"
    ]
    mine = next(r for r in rows if r["method"] == real.NETWORK)
    np.testing.assert_allclose(mine["mae_mm"], next(iter(real.pooled(ref).values())), rtol=1e-4)
    best = min(r["mae_mm"] for r in rows if r["method"] in real.CLASSICAL)
    md = (out / "real_loso.md").read_text()
    assert f"| {mine['mae_mm'] / best:.3f} |" in md and "of 1 rows" in md
    # per frame: the pooled row is their pixel-weighted mean, one frame here
    by_frame = json.loads((out / "real_loso.json").read_text())["by_frame"]
    net = [r for r in by_frame if r["method"] == real.NETWORK]
    assert len(net) == 1 and net[0]["sensor"] == "A"
    pooled = sum(r["mae_mm"] * r["pixels"] for r in net) / sum(r["pixels"] for r in net)
    np.testing.assert_allclose(pooled, mine["mae_mm"], rtol=1e-6)
    assert "## Per frame" in md and "| transfer | A |" in md.split("## Per frame")[1]
    # --working-width 0: the network at each frame's own size (its checkpoint's: half of it)
    native = tmp_path / "native"
    assert real_loso.main([*argv[:-1], str(native), "--working-width", "0"]) == 0
    rows0 = json.loads((native / "real_loso.json").read_text())["rows"]
    mine0 = next(r for r in rows0 if r["method"] == real.NETWORK)
    assert mine0["mae_mm"] != mine["mae_mm"]
    net0 = NetworkCompleter(ckpt, "cpu", keep_valid=True, working_width=0)
    _, f, mask, _ = next(x for x in real.scored_frames(sets) if x[3] == "A")
    want = np.abs(net0.complete(f.rgb, f.depth_raw, f.camera)[mask] - f.depth_gt[mask]).mean()
    np.testing.assert_allclose(mine0["mae_mm"], want * 1000, rtol=1e-4)
    with pytest.raises(FileNotFoundError, match=r"imported/c: no frames\.jsonl"):
        real_loso.main(["--sets", str(sets), "--checkpoints", f"c={ckpt}"])
    with pytest.raises(ValueError, match="expected NAME=CHECKPOINT"):
        real_loso.main(["--sets", str(sets), "--checkpoints", str(ckpt)])


def test_border_bench_splits_each_rows_pixels_into_border_and_interior_holes(tmp_path):
    from bench import real_border, real_loso

    d = np.ones((20, 30), np.float32)
    d[:, :4] = 0  # a band at the left side
    d[8:12, 14:18] = 0  # a hole inside
    d[0, 20] = 0  # a pixel on the top row
    b = real_border.border_holes(d)
    assert b[:, :4].all() and b[0, 20] and not b[8:12, 14:18].any() and b.sum() == 81
    sets, ckpt = _two_sensor_sets(tmp_path)
    args = ["--sets", str(sets), "--checkpoints", f"a={ckpt}", "--out"]
    assert real_border.main([*args, str(tmp_path / "border")]) == 0
    assert real_loso.main([*args, str(tmp_path / "loso")]) == 0
    parts = json.loads((tmp_path / "border" / "real_border.json").read_text())["rows"]
    pooled = json.loads((tmp_path / "loso" / "real_loso.json").read_text())["rows"]
    assert {r["sensor"] for r in parts} == {"A"} and {r["region"] for r in parts} == {
        "border",
        "interior",
    }
    for row in pooled:
        mine = [r for r in parts if r["method"] == row["method"]]
        assert sum(r["pixels"] for r in mine) == row["pixels"]
        total = sum(r["mae_mm"] * r["pixels"] for r in mine if r["pixels"])
        np.testing.assert_allclose(total / row["pixels"], row["mae_mm"], rtol=1e-5)


def test_fill_distance_bins_every_hole_pixel_and_enlarging_makes_far_holes(tmp_path):
    from bench import fill_distance

    data = make_toy_dataset(tmp_path / "toy", scenes=2, views=2, w=64, h=48)
    out = {}
    for k in (1, 4):
        o = tmp_path / f"x{k}"
        argv = ["--data", str(data), "--enlarge", str(k), "--out", str(o)]
        assert fill_distance.main(argv) == 0
        out[k] = json.loads((o / "fill_distance.json").read_text())["rows"]
        for lab in {r["distance_px"] for r in out[k]}:
            shares = [r["closest_share"] for r in out[k] if r["distance_px"] == lab]
            assert len(shares) == len(fill_distance.METHODS)
            assert sum(shares) == pytest.approx(1.0)  # one closest fill a pixel
        assert "| distance (px) | pixels |" in (o / "fill_distance.md").read_text()
    # the val frames' own holes are all in the enlarged set, and the enlarged reach farther
    pixels = {k: {r["distance_px"]: r["pixels"] for r in rows} for k, rows in out.items()}
    assert sum(pixels[4].values()) > sum(pixels[1].values())
    far = [lab for lab in pixels[4] if lab not in ("0-2", "2-5")]
    assert sum(pixels[4][lab] for lab in far) > sum(pixels[1].get(lab, 0) for lab in far)
    with pytest.raises(ValueError, match="--enlarge must be at least 1"):
        fill_distance.main(["--data", str(data), "--enlarge", "0.5"])
    # --moved: each frame under other frames' holes, moved: more scored pixels than its own
    o = tmp_path / "moved"
    assert fill_distance.main(["--data", str(data), "--moved", "3", "--out", str(o)]) == 0
    body = json.loads((o / "fill_distance.json").read_text())
    assert body["meta"]["frames"] == 3 * 2  # 2 val frames, 3 draws each
    moved = sum(r["pixels"] for r in body["rows"] if r["method"] == "nearest")
    assert moved > 0 and "moved (3 draws a frame)" in (o / "fill_distance.md").read_text()
    with pytest.raises(ValueError, match="--moved"):
        fill_distance.main(["--data", str(data), "--moved", "2", "--enlarge", "2"])


def test_colorization_order_bench_times_both_orders_on_every_scored_frame(tmp_path, monkeypatch):
    from bench import colorization_order

    sets = tmp_path / "sets"
    make_toy_dataset(sets / "transfer", scenes=2, views=1, w=64, h=48)
    ckpt = _tiny_checkpoint(tmp_path / "net.pt", train_width=32)
    monkeypatch.setattr(colorization_order, "TIMED_SIZE", (64, 48))  # also at full size
    out = tmp_path / "out"
    argv = ["--sets", str(sets), "--checkpoint", str(ckpt), "--rounds", "1", "--out", str(out)]
    colorization_order.main([*argv, "--network-rounds", "1"])
    body = json.loads((out / "colorization_order.json").read_text())
    sizes = {(r["frame"], r["size"]) for r in body["rows"]}
    frames = {f for f, _ in sizes}
    assert len(frames) == 2 and {s for _, s in sizes} == {"32x24", "64x48"}
    assert len(body["rows"]) == 2 * len(sizes)  # both orders for each case
    assert all(r["seconds"] > 0 for r in body["rows"])
    assert body["max_difference_m"] < 1e-5  # the same system, the same solution
    assert "dissection / minimum degree" in (out / "colorization_order.md").read_text()
    # the network's path timed with each order, beside the joint bilateral fill
    assert set(body["predict_seconds"]) == {
        "joint_bilateral",
        "network, dissection",
        "network, minimum_degree",
    }
    assert all(v > 0 for v in body["predict_seconds"].values())
    # the order reaches the fills the network path makes (an unknown one is refused there)
    depth = np.full((8, 9), 1.0, np.float32)
    depth[3:5, 3:5] = 0
    with pytest.raises(ValueError, match="bogus"):
        colorization_order._InOrder(
            colorization_order.get_completer("colorization"), "bogus"
        ).complete(np.zeros((8, 9, 3), np.uint8), depth, None)


def test_selfval_bench_scores_every_step_and_names_the_self_validations_choice(tmp_path):
    """A tiny tuning on one camera's own frames with self-validation views (validated and
    kept every 2 steps): every step checkpoint is scored on that camera's rows as
    bench/real_loso.py scores a checkpoint, beside its self-validation from eval.jsonl; the
    summary's chosen step is the lowest self-validation."""
    from bench import real_loso, real_selfval
    from bench.real_selfsup_set import write_selfsup_set
    from model.completers import get_completer
    from model.data import AugmentConfig, DataConfig, SourceConfig
    from model.train import EvalConfig, OptimConfig, TrainConfig, train
    from realdata.frames import iter_frames

    sets, _ = _two_sensor_sets(tmp_path)
    fx = next(iter_frames(sets / "imported" / "a")).camera.intrinsics.fx / 2
    own = tmp_path / "own"
    write_selfsup_set(sets / "imported", ["a"], own, fx, val_holes=True)
    cfg = TrainConfig(
        model=ModelConfig(width=0.25),
        optim=OptimConfig(steps=4, batch_size=2, lr=2e-3, warmup_steps=1),
        data=DataConfig(
            sources=(SourceConfig(str(own), domain="real", transfer_holes=1.0),),
            augment=AugmentConfig(hflip=False, crop_hw=(16, 16)),
        ),
        eval=EvalConfig(every=2, region="holes"),
        log_every=2,
        checkpoint_every=2,
        keep_every=2,
        tensorboard=False,
    )
    run = tmp_path / "run"
    train(cfg, None, run, device="cpu")
    out = tmp_path / "out"
    argv = ["--sets", str(sets), "--runs", f"a={run}", "--out", str(out), "--threads", "1"]
    assert real_selfval.main(argv) == 0
    body = json.loads((out / "real_selfval.json").read_text())
    evals = {json.loads(x)["step"]: json.loads(x) for x in (run / "eval.jsonl").open()}
    rows = body["rows"]
    assert sorted(r["step"] for r in rows) == [2, 4] and {r["set"] for r in rows} == {"transfer"}
    for r in rows:
        want = evals[r["step"]]["domains"]["real"]["holes_MAE"] * 1000
        np.testing.assert_allclose(r["selfval_mm"], want, rtol=1e-9)
        ckpt = run / "checkpoints" / f"step_{r['step']:07d}.pt"
        loso = tmp_path / f"loso{r['step']}"
        assert real_loso.main(["--sets", str(sets), "--checkpoints", f"a={ckpt}",
                               "--out", str(loso)]) == 0  # fmt: skip
        ref = json.loads((loso / "real_loso.json").read_text())["rows"]
        net = next(x for x in ref if x["method"] == real.NETWORK and x["set"] == "transfer")
        np.testing.assert_allclose(r["mae_mm"], net["mae_mm"], rtol=1e-5)
        best = min(x["mae_mm"] for x in ref if x["method"] in real.CLASSICAL)
        np.testing.assert_allclose(body["summary"][0]["best_classical_mm"], best, rtol=1e-6)
    s = body["summary"][0]
    assert s["chosen_step"] == min(rows, key=lambda r: r["selfval_mm"])["step"]
    assert s["last_step"] == 4 and s["oracle_mm"] == min(r["mae_mm"] for r in rows)
    assert "Chosen below last on" in (out / "real_selfval.md").read_text()
    # beside it, the classical completers on the same self-validation views (the val frame)
    view = next(f for f in iter_frames(own) if f.record.split == "val")
    mask = (view.depth_raw <= 0) & (view.depth_gt > 0)
    errs = {
        m: np.abs(get_completer(m).complete(view.rgb, view.depth_raw, view.camera)[mask]
                  - view.depth_gt[mask]).mean() * 1000
        for m in real.CLASSICAL
    }  # fmt: skip
    np.testing.assert_allclose(s["selfval_best_classical_mm"], min(errs.values()), rtol=1e-5)
    assert s["chosen_selfval_mm"] == min(r["selfval_mm"] for r in rows)
    bare = tmp_path / "bare"
    (bare / "checkpoints").mkdir(parents=True)
    (bare / "eval.jsonl").write_text("")
    with pytest.raises(FileNotFoundError, match="keep_every"):
        real_selfval.main(["--sets", str(sets), "--runs", f"a={bare}"])
