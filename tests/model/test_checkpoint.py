"""Checkpoints: round trip of the network and its config, clear errors, no stale temp files."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from model.checkpoint import (
    average_checkpoints,
    load_checkpoint,
    load_network,
    model_config,
    remove_stale_temp_files,
    save_checkpoint,
)
from model.cli import main as model_main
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


def _saved(path, cfg, net, scale=None):
    obj = {"model": net.state_dict(), "model_config": to_dict(cfg), "step": 1}
    obj["pixel_scale"] = scale or {"width": 48, "fx": 40.0}
    save_checkpoint(obj, path)
    return path


def test_average_is_the_mean_of_the_weights_and_runs_as_a_network(tmp_path):
    cfg, a = _tiny()
    torch.manual_seed(1)
    b = DepthCompletionNet(cfg).eval()
    pa, pb = _saved(tmp_path / "a.pt", cfg, a), _saved(tmp_path / "b.pt", cfg, b)
    soup = average_checkpoints([pa, pb])
    sa, sb = a.state_dict(), b.state_dict()
    for k, v in soup["model"].items():
        assert v.dtype == sa[k].dtype
        if v.is_floating_point():
            torch.testing.assert_close(v, (sa[k] + sb[k]) / 2)
    assert not torch.equal(soup["model"]["head.weight"], sa["head.weight"])
    assert soup["pixel_scale"] == {"width": 48, "fx": 40.0}
    assert soup["averaged_from"] == [str(pa), str(pb)]
    assert (
        model_main(["average", "--checkpoints", str(pa), str(pb), "--out", str(tmp_path / "s.pt")])
        == 0
    )
    net = load_network(tmp_path / "s.pt")
    x = torch.rand(1, 3, 32, 48), torch.rand(1, 1, 32, 48) + 0.5, torch.ones(1, 1, 32, 48)
    with torch.no_grad():
        assert torch.isfinite(net(*x)).all()
    # one network averaged with itself is itself
    same = average_checkpoints([pa, pa])["model"]
    assert all(torch.equal(same[k], sa[k]) for k in sa)


def test_average_refuses_other_networks_scales_and_its_own_inputs(tmp_path, capsys):
    cfg, a = _tiny()
    pa = _saved(tmp_path / "a.pt", cfg, a)
    wide = ModelConfig(encoder="resnet18", width=0.25, upsampling="bilinear")
    pw = _saved(tmp_path / "wide.pt", wide, DepthCompletionNet(wide))
    with pytest.raises(ValueError, match=r"a\.pt and .*wide\.pt: other networks.*width"):
        average_checkpoints([pa, pw])
    ps = _saved(tmp_path / "scale.pt", cfg, a, scale={"width": 96, "fx": 80.0})
    with pytest.raises(ValueError, match=r"scale\.pt: trained at other pixel scales"):
        average_checkpoints([pa, ps])
    with pytest.raises(ValueError, match="no checkpoints"):
        average_checkpoints([])
    before = pa.read_bytes()
    assert model_main(["average", "--checkpoints", str(pa), str(ps), "--out", str(pa)]) == 2
    assert "is one of the checkpoints to average" in capsys.readouterr().err
    assert pa.read_bytes() == before
