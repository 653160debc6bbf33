"""Each console script runs from a subprocess: render -> check -> train -> evaluate, tiny."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def run(*args: str, ok: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [str(BIN / args[0]), *args[1:]], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    if ok:
        assert proc.returncode == 0, f"{args}: rc {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.mark.parametrize(
    "cmd",
    [
        ("synth", "render"),
        ("synth", "sample"),
        ("realdata", "check"),
        ("realdata", "info"),
        ("model", "train"),
        ("model", "evaluate"),
    ],
)
def test_help(cmd):
    top = run(cmd[0], "--help")
    assert cmd[1] in top.stdout
    sub = run(*cmd, "--help")
    assert "usage:" in sub.stdout


@pytest.mark.blender
def test_render_check_train_evaluate_end_to_end(tmp_path):
    data = tmp_path / "data"

    def render(out, workers: str) -> dict:
        r = run("synth", "render", "--config", "configs/synth/tiny.yaml", "--out", str(out),
                "--scenes", "2", "--seed", "3", "--workers", workers)  # fmt: skip
        return json.loads(r.stdout)

    summary = render(data, "1")
    assert summary["rendered"] == 2 and summary["frames"] == 8 and not summary["failed"]
    # a rerun resumes: nothing left to render
    again = render(data, "1")
    assert again["rendered"] == 0 and again["skipped"] == 2
    other_seed = run("synth", "render", "--config", "configs/synth/tiny.yaml", "--out", str(data),
                     "--scenes", "2", "--seed", "4", ok=False)  # fmt: skip
    assert other_seed.returncode == 2 and "another seed or config" in other_seed.stderr
    # the same scenes rendered in this process give the same geometry passes
    inproc = tmp_path / "inproc"
    render(inproc, "0")
    for rel in (
        "scenes/scene_000001/view_02/depth_gt.png",
        "scenes/scene_000001/view_02/instance.png",
        "scenes/scene_000001/scene.json",
    ):
        assert (data / rel).read_bytes() == (inproc / rel).read_bytes(), rel
    assert "8 of 8 frames valid" in run("realdata", "check", str(data)).stdout
    info = json.loads(run("realdata", "info", str(data)).stdout)
    assert info["splits"] == {"train": 4, "val": 4}

    run(
        "model",
        "train",
        "--config",
        "configs/train/tiny.yaml",
        "--data",
        str(data),
        "--out",
        str(tmp_path / "run"),
        "--device",
        "cpu",
    )
    ckpt = tmp_path / "run" / "checkpoints" / "last.pt"
    assert ckpt.is_file()
    ev = run(
        "model",
        "evaluate",
        "--checkpoint",
        str(ckpt),
        "--data",
        str(data),
        "--split",
        "val",
        "--out",
        str(tmp_path / "eval"),
        "--device",
        "cpu",
        "--figures",
        "1",
    )
    assert "| network | holes |" in ev.stdout
    assert (tmp_path / "eval" / "report.md").is_file()


def test_config_errors_name_the_key_and_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("scene:\n  rig:\n    veiws: 4\n")
    r = run(
        "synth",
        "render",
        "--config",
        str(bad),
        "--out",
        str(tmp_path / "o"),
        "--scenes",
        "1",
        ok=False,
    )
    assert r.returncode == 2
    assert "bad.yaml" in r.stderr and "unknown key 'veiws'" in r.stderr
    r = run(
        "model",
        "train",
        "--data",
        str(tmp_path),
        "--out",
        str(tmp_path / "run"),
        "--set",
        "optim.step=3",
        ok=False,
    )
    assert r.returncode == 2 and "unknown key 'step'" in r.stderr


def test_realdata_check_reports_a_broken_frame(toy_dataset):
    rgb = next((toy_dataset / "scenes").glob("*/*/rgb.png"))
    rgb.write_bytes(b"not a png")
    r = run("realdata", "check", str(toy_dataset), ok=False)
    assert r.returncode == 1
    assert str(rgb) in r.stderr and "not a readable PNG" in r.stderr
