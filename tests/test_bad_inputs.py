"""Inputs that lie, table-driven: each case runs a command as a user would and checks its exit
code (0 all good, 1 finished with skipped items, 2 refused), that the message names the file
and the problem, and that the files made before are unchanged (hashes).

The cases are the rows of the README's "Bad input" table; a case builds its own inputs from a
toy dataset, a capture folder or a checkpoint made here.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from model.checkpoint import save_checkpoint
from model.cli import main as model_main
from model.network import DepthCompletionNet, ModelConfig
from realdata.cli import main as realdata_main
from realdata.config import to_dict
from realdata.frames import decode_depth, read_manifest, read_png, write_png
from realdata.toy import make_toy_dataset
from synth.cli import main as synth_main

TINY_TRAIN = [
    "model.width=0.125",
    "optim.steps=2",
    "optim.batch_size=2",
    "data.augment.crop_hw=[32,48]",
    "eval.max_frames=1",
    "tensorboard=false",
]


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _frame_files(ds: Path, key: str) -> list[Path]:
    return [ds / r.paths[key] for r in read_manifest(ds)]


def _edit_cameras(ds: Path, edit: Callable[[dict], None]) -> None:
    for p in _frame_files(ds, "camera"):
        cam = json.loads(p.read_text())
        edit(cam)
        p.write_text(json.dumps(cam))


def _rewrite_depth(ds: Path, key: str, f: Callable[[np.ndarray], np.ndarray]) -> None:
    for p in _frame_files(ds, key):
        write_png(p, f(read_png(p)).astype(np.uint16))


def _checkpoint(path: Path) -> Path:
    torch.manual_seed(0)
    cfg = ModelConfig(width=0.125, upsampling="bilinear")
    save_checkpoint(
        {"model": DepthCompletionNet(cfg).state_dict(), "model_config": to_dict(cfg)}, path
    )
    return path


def _capture(root: Path, intrinsics: str | None = None, pose: str | None = None) -> Path:
    """A capture-layout folder of one scene, two cameras; the second camera's intrinsics or
    pose JSON text replaced by ``intrinsics`` / ``pose``."""
    h, w = 48, 64
    intr = {"fx": 60.0, "fy": 60.0, "cx": 31.5, "cy": 23.5, "depth_scale": 0.001}
    for c, cam in enumerate(("cam0", "cam1")):
        d = root / "scene_a" / cam
        d.mkdir(parents=True)
        rgb = np.random.default_rng(c).integers(0, 255, (h, w, 3), dtype=np.uint8)
        cv2.imwrite(str(d / "rgb.png"), rgb)
        cv2.imwrite(str(d / "depth.png"), np.full((h, w), 800, np.uint16))
        text = intrinsics if (c == 1 and intrinsics is not None) else json.dumps(intr)
        (d / "intrinsics.json").write_text(text)
        if c == 1 and pose is not None:
            (d / "pose.json").write_text(pose)
    return root


def _train(ds: Path, tmp: Path, *extra: str) -> list[str]:
    run = ["train", "--config", "configs/train/tiny.yaml", "--data", str(ds)]
    return ["model", *run, "--out", str(tmp / "run"), "--device", "cpu", *extra]


def _import(src: Path, tmp: Path) -> list[str]:
    return ["realdata", "import", "--layout", "capture", str(src), "--out", str(tmp / "out")]


def _predict(ckpt: Path, ds: Path, out: Path) -> list[str]:
    run = ["predict", "--checkpoint", str(ckpt), "--input", str(ds), "--output", str(out)]
    return ["model", *run, "--device", "cpu"]


def _intrinsics(**change) -> str:
    return json.dumps({"fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5, "depth_scale": 0.001, **change})


@dataclass
class Case:
    """One bad input: ``make(tmp)`` builds the inputs and returns the command's argv (its tool
    first) and the file the message must name; ``words`` must be in the message."""

    name: str
    make: Callable[[Path], tuple[list[str], str]]
    code: int
    words: str


def _toy(tmp: Path) -> Path:
    return make_toy_dataset(tmp / "ds", scenes=2, views=2)


def case_mm_with_tenth_mm_scale(tmp):  # millimetre PNGs read at 0.1 mm per unit
    ds = _toy(tmp)
    _rewrite_depth(ds, "depth_raw", lambda u: u // 10)  # 0.1 mm units -> mm
    _rewrite_depth(ds, "depth_gt", lambda u: u // 10)
    return ["realdata", "check", str(ds)], "depth_raw.png"


def case_whole_metres_in_uint16(tmp):
    ds = _toy(tmp)
    _edit_cameras(ds, lambda c: c.update(depth_scale=0.001))
    for key in ("depth_raw", "depth_gt"):  # values 0 or 1: metres as integers
        _rewrite_depth(ds, key, lambda u: np.rint(decode_depth(u, 1e-4)))
    return _train(ds, tmp, "--set", *TINY_TRAIN), "depth_raw.png"


def case_empty_truth(tmp):
    ds = _toy(tmp)
    _rewrite_depth(ds, "depth_gt", lambda u: u * 0)
    return _train(ds, tmp, "--set", *TINY_TRAIN), "depth_gt.png"


def case_nan_principal_point(tmp):
    ds = _toy(tmp)
    _edit_cameras(ds, lambda c: c["intrinsics"].update(cx=float("nan")))
    return ["realdata", "check", str(ds)], "camera.json"


def case_fuse_wrong_units(tmp):
    ds = _toy(tmp)
    _rewrite_depth(ds, "depth_raw", lambda u: u // 10)
    return ["realdata", "fuse", str(ds), "--out", str(tmp / "fused")], "depth_raw.png"


def case_fuse_nan_principal_point(tmp):
    ds = _toy(tmp)
    _edit_cameras(ds, lambda c: c["intrinsics"].update(cx=float("nan")))
    return ["realdata", "fuse", str(ds), "--out", str(tmp / "fused")], "camera.json"


def case_torn_manifest(tmp):
    ds = _toy(tmp)
    with open(ds / "frames.jsonl", "a") as f:
        f.write('{"id": "scene_009/view_00", "sce')
    return ["realdata", "check", str(ds)], "frames.jsonl"


def case_corrupt_rgb(tmp):  # already handled before: kept so it stays so
    ds = _toy(tmp)
    _frame_files(ds, "rgb")[0].write_bytes(b"not a png")
    return ["realdata", "check", str(ds)], "rgb.png"


def case_missing_camera(tmp):
    ds = _toy(tmp)
    _frame_files(ds, "camera")[1].unlink()
    return ["realdata", "check", str(ds)], "camera.json"


def case_train_skips_a_broken_frame(tmp):
    ds = _toy(tmp)
    _frame_files(ds, "rgb")[0].write_bytes(b"not a png")
    return _train(ds, tmp, "--set", *TINY_TRAIN), "rgb.png"


def case_unknown_config_key(tmp):
    return _train(_toy(tmp), tmp, "--set", "optim.nope=1"), "nope"


def case_python_yaml_tag(tmp):
    bad = tmp / "bad.yaml"
    bad.write_text("seed: !!python/object/apply:os.system ['echo pwned']\n")
    argv = ["train", "--config", str(bad), "--data", str(_toy(tmp)), "--out", str(tmp / "r")]
    return ["model", *argv], "bad.yaml"


def case_path_leaves_the_root(tmp):
    ds = _toy(tmp)
    lines = (ds / "frames.jsonl").read_text().splitlines()
    rec = json.loads(lines[0])
    rec["paths"]["rgb"] = "../../outside.png"
    (ds / "frames.jsonl").write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    return ["realdata", "check", str(ds)], "frames.jsonl"


def case_import_negative_focal(tmp):
    src = _capture(tmp / "cap", intrinsics=_intrinsics(fx=-60))
    return _import(src, tmp), "cam1/intrinsics.json"


def case_import_malformed_intrinsics(tmp):
    src = _capture(tmp / "cap", intrinsics='{"fx": 60, "fy": ')
    return _import(src, tmp), "cam1/intrinsics.json"


def case_import_negative_depth_scale(tmp):
    src = _capture(tmp / "cap", intrinsics=_intrinsics(depth_scale=-0.001))
    return _import(src, tmp), "cam1/intrinsics.json"


def case_import_nan_pose(tmp):
    T = np.eye(4).tolist()
    T[0][3] = float("nan")
    src = _capture(tmp / "cap", pose=json.dumps({"T_world_cam": T}))
    return _import(src, tmp), "cam1/pose.json"


def case_checkpoint_of_wrong_content(tmp):
    ds = _toy(tmp)
    torch.save({"hello": 1}, tmp / "wrong.pt")
    return _predict(tmp / "wrong.pt", ds, tmp / "pred"), "wrong.pt"


def case_predict_into_its_input(tmp):
    ds = _toy(tmp)
    out = _frame_files(ds, "depth_raw")[0].parent
    return _predict(_checkpoint(tmp / "ck" / "c.pt"), ds, out), str(out)


def case_predict_skips_a_broken_frame(tmp):
    ds = _toy(tmp)
    _frame_files(ds, "depth_raw")[0].write_bytes(b"broken")
    return _predict(_checkpoint(tmp / "ck" / "c.pt"), ds, tmp / "pred"), "depth_raw.png"


def _evaluate(ckpt: Path, ds: Path, out: Path) -> list[str]:
    run = ["evaluate", "--checkpoint", str(ckpt), "--data", str(ds), "--split", "val"]
    return ["model", *run, "--out", str(out), "--device", "cpu", "--figures", "0"]


def case_evaluate_wrong_units(tmp):  # every val frame refused: nothing to score
    ds = _toy(tmp)
    _rewrite_depth(ds, "depth_raw", lambda u: u // 10)
    return _evaluate(_checkpoint(tmp / "ck" / "c.pt"), ds, tmp / "ev"), "depth_raw.png"


def case_evaluate_skips_a_broken_frame(tmp):
    ds = _toy(tmp)
    val = [r for r in read_manifest(ds) if r.split == "val"]
    (ds / val[0].paths["depth_gt"]).write_bytes(b"broken")
    return _evaluate(_checkpoint(tmp / "ck" / "c.pt"), ds, tmp / "ev"), "depth_gt.png"


def case_predict_wrong_units(tmp):
    ds = _toy(tmp)
    _rewrite_depth(ds, "depth_raw", lambda u: u // 10)
    return _predict(_checkpoint(tmp / "ck" / "c.pt"), ds, tmp / "pred"), "depth_raw.png"


class _Payload:
    def __reduce__(self):
        return (print, ("code ran from a checkpoint",))


def case_malicious_pickle_checkpoint(tmp):  # already handled before (weights_only)
    ds = _toy(tmp)
    torch.save({"model": _Payload(), "model_config": {}}, tmp / "evil.pt")
    return _predict(tmp / "evil.pt", ds, tmp / "pred"), "evil.pt"


def case_wrong_size_png(tmp):  # already handled before
    ds = _toy(tmp)
    p = _frame_files(ds, "depth_gt")[0]
    write_png(p, np.zeros((10, 12), np.uint16))
    return ["realdata", "check", str(ds)], "depth_gt.png"


def _render(tmp: Path, *overrides: str) -> list[str]:
    cfg = ["--config", "configs/synth/demo.yaml", "--out", str(tmp / "r"), "--scenes", "1"]
    return ["synth", "render", *cfg, "--set", *overrides]


def case_cad_folder_missing(tmp):
    folder = tmp / "no_such_cad"
    return _render(tmp, f"scene.parts.cad_folder={folder}"), str(folder)


def case_only_bad_cad_files(tmp):
    folder = tmp / "cad"
    folder.mkdir()
    (folder / "broken.stl").write_bytes(b"solid x\nfacet normal 0 0\nendsolid\n")
    return _render(tmp, f"scene.parts.cad_folder={folder}", "scene.parts.families=[]"), str(folder)


CASES = [
    Case("mm PNG read at 0.1 mm/unit", case_mm_with_tenth_mm_scale, 1, "10x too small"),
    Case("whole metres in uint16", case_whole_metres_in_uint16, 2, "metres stored as uint16"),
    Case("all-zero depth_gt", case_empty_truth, 2, "no valid ground truth"),
    Case("camera.json cx NaN", case_nan_principal_point, 1, "principal point must be finite"),
    Case("fuse: wrong units", case_fuse_wrong_units, 1, "failed and was skipped"),
    Case("fuse: camera.json cx NaN", case_fuse_nan_principal_point, 1, "principal point"),
    Case("torn last manifest line", case_torn_manifest, 2, "rerun the command"),
    Case("corrupt rgb PNG", case_corrupt_rgb, 1, "rgb"),
    Case("missing camera.json", case_missing_camera, 1, "camera.json is missing"),
    Case("train with a broken frame", case_train_skips_a_broken_frame, 1, "skipping broken frame"),
    Case("unknown config key", case_unknown_config_key, 2, "nope"),
    Case("!!python YAML tag", case_python_yaml_tag, 2, "bad.yaml"),
    Case("manifest path leaves the root", case_path_leaves_the_root, 2, "leaves the root"),
    Case("import: fx < 0", case_import_negative_focal, 2, "focal lengths must be positive"),
    Case(
        "import: malformed intrinsics.json", case_import_malformed_intrinsics, 2, "not valid JSON"
    ),
    Case("import: negative depth_scale", case_import_negative_depth_scale, 2, "depth_scale must"),
    Case("import: NaN pose", case_import_nan_pose, 2, "T_world_cam must be finite"),
    Case("checkpoint of wrong content", case_checkpoint_of_wrong_content, 2, "not a checkpoint"),
    Case("evaluate: wrong units", case_evaluate_wrong_units, 2, "no frames in split"),
    Case("evaluate with a broken frame", case_evaluate_skips_a_broken_frame, 1, "skipping"),
    Case("predict: wrong units", case_predict_wrong_units, 1, "10x too small"),
    Case("malicious pickle checkpoint", case_malicious_pickle_checkpoint, 2, "not a readable"),
    Case("wrong-size depth PNG", case_wrong_size_png, 1, "!= camera"),
    Case("predict into its input folder", case_predict_into_its_input, 2, "holds input files"),
    Case("predict with a broken frame", case_predict_skips_a_broken_frame, 1, "skipping broken"),
    Case("cad_folder missing", case_cad_folder_missing, 2, "CAD folder not found"),
    Case("only bad CAD files, no families", case_only_bad_cad_files, 2, "no part to place"),
]

MAINS = {"model": model_main, "realdata": realdata_main, "synth": synth_main}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input(case: Case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    argv, names = case.make(tmp_path)
    before = _hashes(tmp_path)
    code = MAINS[argv[0]](argv[1:])
    err = capsys.readouterr().err
    assert code == case.code, err[-2000:]
    assert names in err, err[-2000:]
    assert case.words in err, err[-2000:]
    after = _hashes(tmp_path)
    changed = [k for k, v in before.items() if after.get(k) != v]
    assert not changed, f"files made before were changed or removed: {changed}"
    assert "Traceback" not in err
    for p in [*tmp_path.rglob("*.json"), *tmp_path.rglob("*.jsonl")]:  # no NaN, Infinity
        if str(p.relative_to(tmp_path)) not in before:
            docs = p.read_text().splitlines() if p.suffix == ".jsonl" else [p.read_text()]
            for doc in docs:
                json.loads(doc, parse_constant=lambda c, p=p: pytest.fail(f"{p}: {c}"))


def test_a_failed_import_leaves_no_dataset_behind(tmp_path):
    src = _capture(tmp_path / "cap", intrinsics='{"fx": 60, "fy": ')
    out = tmp_path / "out"
    assert realdata_main(["import", "--layout", "capture", str(src), "--out", str(out)]) == 2
    assert not out.exists() or not any(out.iterdir())


def test_empty_truth_writes_valid_json_and_no_checkpoint_pretends(tmp_path, capsys, monkeypatch):
    """Some frames have truth, the val frames none: training runs, the summary stays JSON."""
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    ds = _toy(tmp_path)
    for r in read_manifest(ds):
        if r.split == "val":
            p = ds / r.paths["depth_gt"]
            write_png(p, read_png(p) * 0)
    code = model_main(_train(ds, tmp_path, "--set", *TINY_TRAIN)[1:])
    out = capsys.readouterr()
    assert code == 1  # the val frames without truth are skipped, and counted
    summary = json.loads(out.out[out.out.index("{") :], parse_constant=pytest.fail)
    assert summary["skipped_frames"] == 2 and summary["best_score"] is None


@pytest.mark.parametrize("method", ["network", "nearest", "joint_bilateral", "ip_basic"])
def test_complete_api_never_invents_depth(method, tmp_path):
    """``complete()``: +inf is a hole, no valid pixel gives an empty result, integer depth
    (millimetres, usually) is refused, for the network as for the classical fills."""
    from model.completers import get_completer
    from model.inference import NetworkCompleter

    c = (
        NetworkCompleter(_checkpoint(tmp_path / "c.pt"), "cpu")
        if method == "network"
        else get_completer(method)
    )
    rgb = np.full((48, 64, 3), 90, np.uint8)
    depth = np.full((48, 64), 0.6, np.float32)
    with_inf = depth.copy()
    with_inf[10:20, 10:20] = np.inf
    out = c.complete(rgb, with_inf, None)
    assert np.isfinite(out).all() and out.max() < 0.7  # the inf pixels are filled as holes
    for empty in (np.zeros_like(depth), np.full_like(depth, np.nan)):
        assert not c.complete(rgb, empty, None).any()
    with pytest.raises(ValueError, match="uint16"):
        c.complete(rgb, (depth * 1000).astype(np.uint16), None)


def test_a_run_killed_while_saving_resumes_and_leaves_no_temp_file(tmp_path, monkeypatch):
    """The temporary file of a save that a kill interrupted goes at the next save; the rerun
    resumes from last.pt and ends where an uninterrupted run would."""
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    ds = _toy(tmp_path)
    argv = _train(ds, tmp_path, "--set", *TINY_TRAIN)[1:]
    assert model_main(argv) == 0
    ckpts = tmp_path / "run" / "checkpoints"
    stale = ckpts / ".last.pt.424242.tmp"
    stale.write_bytes(b"half a checkpoint")
    more = [a if a != "optim.steps=2" else "optim.steps=3" for a in argv]
    assert model_main(more) == 2  # another config into the same run folder is refused...
    assert stale.exists()  # ...before anything is written
    assert model_main(argv) == 0  # the same config: resumes, finds nothing left to do
    assert not [p.name for p in ckpts.iterdir() if p.name.endswith(".tmp")]
