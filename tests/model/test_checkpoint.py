"""Checkpoints: round trip of the network and its config, clear errors, no stale temp files."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from model.checkpoint import (
    load_checkpoint,
    load_network,
    model_config,
    remove_stale_temp_files,
    save_checkpoint,
)
from model.network import DepthCompletionNet, ModelConfig
from realdata.config import to_dict


def _tiny() -> tuple[ModelConfig, DepthCompletionNet]:
    torch.manual_seed(0)
    cfg = ModelConfig(encoder="resnet18", width=0.125, upsampling="bilinear")
    net = DepthCompletionNet(cfg)
    torch.nn.init.normal_(net.head.weight, std=1e-2)
    return cfg, net.eval()


def test_round_trip_gives_the_same_network_and_config(tmp_path):
    cfg, net = _tiny()
    path = tmp_path / "c" / "last.pt"
    save_checkpoint({"model": net.state_dict(), "model_config": to_dict(cfg), "step": 3}, path)
    loaded = load_network(path)
    x = torch.rand(1, 3, 32, 48), torch.rand(1, 1, 32, 48) + 0.5, torch.ones(1, 1, 32, 48)
    with torch.no_grad():
        assert torch.equal(loaded(*x), net(*x))
    got, _ = model_config(load_checkpoint(path), str(path))
    assert got == cfg
    assert load_checkpoint(path)["step"] == 3


def test_temp_files_of_a_killed_save_are_found_and_removed(tmp_path):
    _, net = _tiny()
    stale = tmp_path / ".last.pt.999999.tmp"
    stale.write_bytes(b"x" * 1000)
    save_checkpoint({"model": net.state_dict()}, tmp_path / "best.pt")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".last.pt.999999.tmp", "best.pt"]
    assert remove_stale_temp_files(tmp_path) == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.pt"]


@pytest.mark.parametrize(
    "content, words",
    [
        ({"hello": 1}, "not a checkpoint of this project (no model, model_config"),
        ([1, 2, 3], "holds a list, not a dict"),
    ],
)
def test_a_torch_file_that_is_not_a_checkpoint_is_named(tmp_path, content, words):
    path = tmp_path / "wrong.pt"
    torch.save(content, path)
    with pytest.raises(ValueError, match=r"wrong\.pt") as err:
        load_network(path)
    assert words in str(err.value)


def test_garbage_and_missing_files_are_named(tmp_path):
    path = tmp_path / "garbage.pt"
    path.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match=r"garbage\.pt: not a readable checkpoint"):
        load_checkpoint(path)
    with pytest.raises(FileNotFoundError, match=r"absent\.pt: checkpoint not found"):
        load_checkpoint(tmp_path / "absent.pt")


def test_loading_a_network_does_not_import_the_trainer():
    code = (
        "import sys, model.checkpoint, model.inference, model.export, model.evaluate;"
        "print('model.train' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
