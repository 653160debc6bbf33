"""Inference: the network behind complete(), folder prediction, ONNX export with parity."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from model.cli import main
from model.inference import NetworkCompleter, complete, find_pairs
from model.network import DepthCompletionNet, ModelConfig
from realdata.camera import CameraInfo, Intrinsics
from realdata.config import to_dict
from realdata.frames import decode_depth, encode_depth, iter_frames, read_png, write_png
from realdata.toy import toy_view


@pytest.fixture
def checkpoint(tmp_path):
    """A checkpoint of a network whose output differs from its fill (perturbed head)."""
    torch.manual_seed(0)
    cfg = ModelConfig(encoder="resnet18", upsampling="unpool")
    net = DepthCompletionNet(cfg)
    torch.nn.init.normal_(net.head.weight, std=1e-3)
    path = tmp_path / "ckpt.pt"
    torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, path)
    return path


def _predict(checkpoint, src, out, *extra: str) -> int:
    args = ["predict", "--checkpoint", str(checkpoint), "--input", str(src), "--output", str(out)]
    return main([*args, "--device", "cpu", *extra])


def test_network_completer_and_complete_agree_and_fill_holes(checkpoint):
    rgb, gt, raw = toy_view(np.random.default_rng(0), 64, 48)
    c = NetworkCompleter(checkpoint, "cpu")
    a = c.complete(rgb, raw, None)
    b = complete(rgb, raw, checkpoint=checkpoint, device="cpu")
    assert a.shape == raw.shape and a.dtype == np.float32
    # two instances of one network: equal up to oneDNN's float rounding (seen: 6e-8 m)
    np.testing.assert_allclose(a, b, atol=1e-6, rtol=0)
    assert (a[raw == 0] > 0).all()
    with pytest.raises(ValueError, match="does not match rgb"):
        c.complete(rgb, raw[:10], None)


def test_predict_on_frame_format_data(checkpoint, toy_dataset, tmp_path, capsys):
    out = tmp_path / "pred"
    assert _predict(checkpoint, toy_dataset, out, "--split", "val") == 0
    rows = [json.loads(ln) for ln in (out / "predictions.jsonl").read_text().splitlines()]
    frames = list(iter_frames(toy_dataset, split="val"))
    assert len(rows) == len(frames) == 4
    c = NetworkCompleter(checkpoint, "cpu", keep_valid=True)  # predict's default
    f = frames[0]
    written = read_png(out / rows[0]["output"]).astype(np.float64) * 0.001
    np.testing.assert_allclose(written, c.complete(f.rgb, f.depth_raw, f.camera), atol=5e-4 + 1e-7)


def test_predict_on_png_pairs_reports_a_broken_pair(checkpoint, tmp_path, capsys):
    src = tmp_path / "pairs"
    rng = np.random.default_rng(1)
    for name in ("a", "b"):
        rgb, gt, raw = toy_view(rng, 64, 48)
        write_png(src / f"{name}_rgb.png", rgb)
        write_png(src / f"{name}_depth.png", encode_depth(raw, 0.001))
    (src / "c_rgb.png").write_bytes(b"garbage")
    (src / "c_depth.png").write_bytes(b"garbage")
    assert [p.name for p in find_pairs(src)] == ["a", "b", "c"]
    out = tmp_path / "pred"
    assert _predict(checkpoint, src, out) == 1  # finished, one pair skipped
    assert sorted(p.name for p in out.glob("*.png")) == ["a.png", "b.png"]
    err = capsys.readouterr()
    assert "skipping broken pair c" in err.err and "c_rgb.png" in err.err
    summary = json.loads(err.out)
    assert summary["written"] == 2 and summary["skipped"][0]["frame"] == "c"
    (src / "d_depth.png").write_bytes(b"x")
    assert _predict(checkpoint, src, out) == 2
    assert "d_depth.png: depth PNG without an RGB PNG" in capsys.readouterr().err


def _with_pixel_scale(checkpoint, tmp_path, width, fx=None):
    ckpt = torch.load(checkpoint, weights_only=True)
    ckpt["pixel_scale"] = {"width": width, "fx": fx}
    path = tmp_path / f"ckpt_w{width}.pt"
    torch.save(ckpt, path)
    return path


def test_a_frame_from_another_camera_runs_at_the_training_pixel_scale(checkpoint, tmp_path):
    rgb, gt, raw = toy_view(np.random.default_rng(3), 128, 96)
    c = NetworkCompleter(_with_pixel_scale(checkpoint, tmp_path, 64), "cpu", keep_valid=True)
    seen = []
    c.net.register_forward_hook(lambda m, args, out: seen.append(tuple(args[0].shape[-2:])))
    out = c.complete(rgb, raw, None)
    # two passes (the frame and its mirror image), both at the training scale
    assert seen == [(48, 64)] * 2 and out.shape == raw.shape and out.dtype == np.float32
    np.testing.assert_array_equal(out[raw > 0], raw[raw > 0])  # measured pixels kept exactly
    assert (out[raw == 0] > 0).all()
    # the network at native resolution gives a different answer in the holes
    native = NetworkCompleter(checkpoint, "cpu", working_width=0, keep_valid=True)
    assert not np.allclose(native.complete(rgb, raw, None)[raw == 0], out[raw == 0])
    # with a camera: the focal-length ratio, whatever the width
    cam = NetworkCompleter(_with_pixel_scale(checkpoint, tmp_path, 64, fx=50.0), "cpu")
    intr = Intrinsics(fx=200.0, fy=200.0, cx=63.5, cy=47.5, width=128, height=96)
    camera = CameraInfo(intr, np.eye(4), 0.001)
    assert cam.scale(128, camera) == pytest.approx(0.25)
    assert cam.scale(128, None) == pytest.approx(0.5)
    seen.clear()
    cam.net.register_forward_hook(lambda m, args, out: seen.append(tuple(args[0].shape[-2:])))
    assert cam.complete(rgb, raw, camera).shape == raw.shape and seen == [(24, 32)] * 2
    with pytest.raises(ValueError, match="working_width"):
        NetworkCompleter(checkpoint, "cpu", working_width=-1)


@pytest.mark.parametrize("fmt", ["npy", "tiff", "png"])
def test_predict_writes_float_depth_and_refuses_to_write_over_its_inputs(
    checkpoint, tmp_path, fmt, capsys
):
    import cv2

    src = tmp_path / "cam"
    rgb, gt, raw = toy_view(np.random.default_rng(4), 64, 48)
    write_png(src / "rgb" / "f.000.png", rgb)
    write_png(src / "depth" / "f.000.png", encode_depth(raw, 0.001))
    before = (src / "depth" / "f.000.png").read_bytes()
    for bad in (src, src / "depth", src / "rgb"):
        assert _predict(checkpoint, src, bad, "--format", fmt) == 2
        assert "holds input files" in capsys.readouterr().err
    assert (src / "depth" / "f.000.png").read_bytes() == before
    assert sorted(p.name for p in src.rglob("*") if p.is_file()) == ["f.000.png", "f.000.png"]
    out = tmp_path / "pred"
    assert _predict(checkpoint, src, out, "--format", fmt, "--refine-valid") == 0
    raw_m = raw.astype(np.float32)
    ref = NetworkCompleter(checkpoint, "cpu").complete(
        rgb, decode_depth(encode_depth(raw_m, 0.001), 0.001)
    )
    path = out / f"f.000.{fmt}"
    if fmt == "npy":
        np.testing.assert_allclose(np.load(path), ref, atol=1e-6, rtol=0)  # not 0.5 mm steps
    elif fmt == "tiff":
        got = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        assert got.dtype == np.float32
        np.testing.assert_allclose(got, ref, atol=1e-6, rtol=0)
    else:
        np.testing.assert_allclose(read_png(path) * 0.001, ref, atol=5e-4 + 1e-7)


def test_onnx_export_matches_pytorch_within_1e4_m(checkpoint, tmp_path):
    pytest.importorskip("onnxruntime", reason="install the project's [export] extra")
    onnx_path = tmp_path / "net.onnx"
    assert (
        main(
            [
                "export",
                "--checkpoint",
                str(checkpoint),
                "--onnx",
                str(onnx_path),
                "--height",
                "48",
                "--width",
                "64",
            ]
        )
        == 0
    )
    parity = json.loads(onnx_path.with_name("net.onnx.parity.json").read_text())
    assert parity["ok"] and parity["max_abs_diff_m"] <= 1e-4
    # and on a real toy frame through ONNX Runtime directly
    import onnxruntime as ort

    from model.data import arrays_to_sample

    rgb, gt, raw = toy_view(np.random.default_rng(2), 64, 48)
    s = arrays_to_sample(rgb, raw)
    feeds = {
        "rgb": s["rgb"][None].numpy(),
        "depth_fill": s["fill"][None].numpy(),
        "mask": s["mask"][None].numpy(),
    }
    (got,) = ort.InferenceSession(str(onnx_path)).run(["depth"], feeds)
    ref = NetworkCompleter(checkpoint, "cpu").complete(rgb, raw, None)
    assert np.abs(got[0, 0] - ref).max() <= 1e-4


def test_flip_averaging_makes_the_network_mirror_equivariant(checkpoint):
    from model.checkpoint import load_network
    from model.inference import run_network

    net = load_network(checkpoint).eval()
    g = torch.Generator().manual_seed(0)
    rgb, fill = torch.rand(1, 3, 32, 48, generator=g), 0.5 + torch.rand(1, 1, 32, 48, generator=g)
    mask = (torch.rand(1, 1, 32, 48, generator=g) > 0.2).float()
    with torch.no_grad():
        one = run_network(net, rgb, fill, mask)
        one_m = run_network(net, rgb.flip(-1), fill.flip(-1), mask.flip(-1)).flip(-1)
        avg = run_network(net, rgb, fill, mask, flip=True)
        avg_m = run_network(net, rgb.flip(-1), fill.flip(-1), mask.flip(-1), flip=True).flip(-1)
    assert (one - one_m).abs().max() > 1e-5  # one pass is not mirror-equivariant
    torch.testing.assert_close(avg, avg_m, atol=1e-6, rtol=0)  # the mean of both is
    torch.testing.assert_close(avg, 0.5 * (one + one_m), atol=1e-6, rtol=0)


def test_a_zero_correction_returns_the_native_fill_at_any_scale(tmp_path):
    """On a resized frame the residual network's correction, not its output, is resized back
    onto the fill made at the frame's resolution: a network that corrects nothing returns that
    fill exactly; resizing the whole output (``native_fill=False``) blurs it."""
    from model.completers import fill_depth

    cfg = ModelConfig(width=0.25, fill="nearest")
    path = tmp_path / "zero.pt"
    torch.save({"model": DepthCompletionNet(cfg).state_dict(), "model_config": to_dict(cfg)}, path)
    path = _with_pixel_scale(path, tmp_path, 64)
    rgb, _, raw = toy_view(np.random.default_rng(5), 128, 96)
    want = fill_depth("nearest", rgb, raw)
    out = NetworkCompleter(path, "cpu", native_fill=True).complete(rgb, raw, None)
    np.testing.assert_allclose(out, want, atol=1e-6, rtol=0)
    blurred = NetworkCompleter(path, "cpu").complete(rgb, raw, None)  # the default
    assert np.abs(blurred - want)[raw == 0].max() > 1e-3


def test_area_resizing_averages_measured_pixels_and_keeps_only_wide_holes():
    """Each output pixel is the mean of the measured pixels it covers; a hole narrower than an
    output pixel closes, a wider one stays, and no hole depth (0) is averaged in."""
    from model.inference import resize_depth_area

    depth = np.zeros((8, 8), np.float32)
    depth[:, :4] = 1.0
    depth[:, 4:] = 2.0
    depth[0, 0] = 0.0  # a 1-pixel hole inside a 2x2 block: closes, the block's mean is 1.0
    depth[4:, 4:] = 0.0  # a 4x4 hole: two 2x2 output pixels wide, stays
    depth[2, 2] = 3.0  # averaged with three 1.0s
    small = resize_depth_area(depth, (4, 4))
    assert small[0, 0] == 1.0
    assert np.isclose(small[1, 1], 1.5)
    assert (small[2:, 2:] == 0).all()
    assert (small[:2, 2:] == 2.0).all()
    big = resize_depth_area(small, (12, 12))  # enlarging by 3: each pixel replicated
    np.testing.assert_array_equal(big[::3, ::3], small)
    np.testing.assert_array_equal(big[1::3, 2::3], small)
    with pytest.raises(ValueError, match="depth_resize"):
        NetworkCompleter("unused.pt", "cpu", depth_resize="bicubic")


def test_depth_resize_decides_what_the_network_sees_on_a_resized_frame(tmp_path, checkpoint):
    """``area`` and ``nearest`` give the network different measured depth on a shrunk frame
    (so different outputs); on a frame at the network's own scale they are the same."""
    rgb, _, raw = toy_view(np.random.default_rng(6), 128, 96)
    raw[np.random.default_rng(7).random(raw.shape) < 0.3] = 0.0  # scattered holes
    scaled = _with_pixel_scale(checkpoint, tmp_path, 64)
    area = NetworkCompleter(scaled, "cpu").complete(rgb, raw, None)
    near = NetworkCompleter(scaled, "cpu", depth_resize="nearest").complete(rgb, raw, None)
    assert np.abs(area - near)[raw == 0].max() > 1e-4
    native = [
        NetworkCompleter(checkpoint, "cpu", working_width=0, depth_resize=m).complete(rgb, raw)
        for m in ("area", "nearest")
    ]
    np.testing.assert_allclose(native[0], native[1], atol=1e-6, rtol=0)  # float noise only
    # model predict's flags reach the completer
    src = tmp_path / "pairs"
    (src / "rgb").mkdir(parents=True)
    (src / "depth").mkdir()
    write_png(src / "rgb" / "a.png", rgb)
    units = np.round(raw * 1000).astype(np.uint16)
    write_png(src / "depth" / "a.png", units)
    flags = ["--working-width", "64", "--depth-resize", "nearest", "--native-fill"]
    assert _predict(checkpoint, src, tmp_path / "out", *flags, "--format", "npy") == 0
    want = NetworkCompleter(
        checkpoint,
        "cpu",
        working_width=64,
        keep_valid=True,
        native_fill=True,
        depth_resize="nearest",
    ).complete(rgb, decode_depth(units, 0.001))
    np.testing.assert_allclose(np.load(tmp_path / "out" / "a.npy"), want, atol=1e-5, rtol=0)


@pytest.mark.parametrize("fill", ["nearest|joint_bilateral", "nearest|telea|joint_bilateral"])
def test_a_choice_of_fills_predicts_and_exports(tmp_path, fill):
    """A pair or a choice of three fills on a resized frame: zero head, the fills' mean; the
    first gate channel high (the pair's tanh gate at +1, the second fill's logit), the second
    fill (made at the frame's own resolution with ``native_fill``); its ONNX graph takes the
    fills as one (N, K, H, W) input and matches PyTorch."""
    from model.completers import check_fill, fill_depth

    cfg = ModelConfig(width=0.25, fill=fill, inputs=("rgb", "depth", "mask", "spread"))
    net = DepthCompletionNet(cfg)
    rgb, _, raw = toy_view(np.random.default_rng(5), 128, 96)
    mean, second = "+".join(check_fill(fill)), check_fill(fill)[1]
    for name, gate in ((mean, 0.0), (second, 50.0)):
        with torch.no_grad():
            net.head.bias[1] = gate
        path = tmp_path / f"choice{gate:g}.pt"
        torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, path)
        out = NetworkCompleter(path, "cpu", native_fill=True).complete(rgb, raw, None)
        np.testing.assert_allclose(out, fill_depth(name, rgb, raw), atol=1e-5, rtol=0)
        scaled = _with_pixel_scale(path, tmp_path, 64)
        out = NetworkCompleter(scaled, "cpu").complete(rgb, raw, None)
        assert out.shape == raw.shape and (out[raw == 0] > 0).all()
    pytest.importorskip("onnxruntime", reason="install the project's [export] extra")
    from model.export import export_and_check

    torch.nn.init.normal_(net.head.weight, std=1e-3)
    path = tmp_path / "choice_perturbed.pt"
    torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, path)
    parity = export_and_check(path, tmp_path / "choice.onnx", 48, 64)
    assert parity["ok"]


@pytest.mark.parametrize("fill", ["nearest|joint_bilateral", "nearest|telea|joint_bilateral"])
def test_the_native_fill_of_a_choice_mixes_the_full_size_fills_by_its_weights(tmp_path, fill):
    """On a resized frame with ``native_fill``, a pair or choice whose head picks its second
    fill everywhere (no correction) returns that fill made at the frame's own size, not the
    fills' mean plus a blurred move toward it."""
    from model.completers import check_fill, fill_depth

    cfg = ModelConfig(width=0.25, fill=fill, inputs=("rgb", "depth", "mask", "spread"))
    net = DepthCompletionNet(cfg)
    with torch.no_grad():
        net.head.weight.zero_()
        net.head.bias.zero_()
        net.head.bias[1] = 50.0  # the pair's gate at +1; the choice's second logit
    path = tmp_path / "pick.pt"
    torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, path)
    path = _with_pixel_scale(path, tmp_path, 64)
    rgb, _, raw = toy_view(np.random.default_rng(5), 128, 96)
    want = fill_depth(check_fill(fill)[1], rgb, raw)
    for flip in (False, True):
        got = NetworkCompleter(path, "cpu", native_fill=True, flip=flip).complete(rgb, raw, None)
        np.testing.assert_allclose(got, want, atol=1e-5, rtol=0)


def test_a_choice_s_fills_made_side_by_side_give_the_same_depth(tmp_path):
    """``fill_threads``: a choice of three fills made in threads (the predict default: torch's
    threads) gives the same fills, and the same depth to float32 precision, as made one after
    another, on a resized frame and with the native fill; a thread count below 1 is
    refused."""
    from model.completers import fill_stack

    fill = "nearest|joint_bilateral|colorization"
    rgb, _, raw = toy_view(np.random.default_rng(6), 128, 96)
    alone = fill_stack(fill, rgb, raw)
    np.testing.assert_array_equal(fill_stack(fill, rgb, raw, threads=3), alone)
    assert np.abs(alone[0] - alone[2])[raw == 0].max() > 1e-3  # three different fills
    with pytest.raises(ValueError, match="threads must be >= 1"):
        fill_stack(fill, rgb, raw, threads=0)
    cfg = ModelConfig(width=0.25, fill=fill, inputs=("rgb", "depth", "mask", "spread"))
    net = DepthCompletionNet(cfg)
    torch.nn.init.normal_(net.head.weight, std=1e-3)
    path = tmp_path / "three.pt"
    torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, path)
    path = _with_pixel_scale(path, tmp_path, 64)
    for native in (False, True):
        one, two = (
            NetworkCompleter(path, "cpu", native_fill=native, fill_threads=k).complete(rgb, raw)
            for k in (1, 2)
        )
        # the same fills; the network's own float32 sums may differ by an ulp from call to
        # call (seen on a loaded 2-core machine)
        np.testing.assert_allclose(two, one, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="fill_threads must be >= 1"):
        NetworkCompleter(path, "cpu", fill_threads=0)


def test_native_fill_of_some_fills_makes_those_at_full_size_and_resizes_the_others(tmp_path):
    """``native_fill="nearest"`` on a resized frame: a choice whose head picks nearest
    everywhere (no correction) returns nearest made at the frame's own size, exactly; one
    that picks joint bilateral returns the joint bilateral made at the network's scale and
    resized back, not the full-size one; a fill not in the choice is refused by name."""
    import cv2

    from model.completers import fill_depth
    from model.inference import resize_frame

    fill = "nearest|telea|joint_bilateral"
    cfg = ModelConfig(width=0.25, fill=fill, inputs=("rgb", "depth", "mask", "spread"))
    rgb, _, raw = toy_view(np.random.default_rng(7), 128, 96)
    for pick, bias in (("nearest", [-50.0, -50.0]), ("joint_bilateral", [0.0, 50.0])):
        net = DepthCompletionNet(cfg)
        with torch.no_grad():
            net.head.weight.zero_()
            net.head.bias.zero_()
            net.head.bias[1:] = torch.tensor(bias)  # the logits of telea and joint bilateral
        path = tmp_path / f"{pick}.pt"
        torch.save({"model": net.state_dict(), "model_config": to_dict(cfg)}, path)
        path = _with_pixel_scale(path, tmp_path, 64)
        got = NetworkCompleter(path, "cpu", native_fill="nearest").complete(rgb, raw, None)
        full = fill_depth(pick, rgb, raw)
        if pick == "nearest":
            np.testing.assert_allclose(got, full, atol=1e-5, rtol=0)
            continue
        small = fill_depth(pick, *resize_frame(rgb, raw, 0.5, "area"))
        want = cv2.resize(small, raw.shape[::-1], interpolation=cv2.INTER_LINEAR)
        np.testing.assert_allclose(got, want, atol=1e-5, rtol=0)
        assert np.abs(got - full)[raw == 0].max() > 1e-3
    with pytest.raises(ValueError, match=r"native_fill 'ip_basic': 'ip_basic' not among"):
        NetworkCompleter(path, "cpu", native_fill="ip_basic")


def test_predict_native_fill_flag_takes_all_fills_or_the_named_ones():
    from model.cli import build_parser

    base = ["predict", "--checkpoint", "c.pt", "--input", "i", "--output", "o"]
    parse = build_parser().parse_args
    assert parse(base).native_fill is False
    assert parse([*base, "--native-fill"]).native_fill is True
    assert parse([*base, "--native-fill", "nearest"]).native_fill == "nearest"
