"""train.device and its kin (cogmodel/device.py): the names, the refusals, CPU copies on disk."""

import pytest
import torch

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.device import on_device, resolve_device, to_cpu
from cogmodel.env.engine import StagHunt
from cogmodel.schema import ConfigError
from cogmodel.train.loop import train
from tests.conftest import compose_smoke

no_cuda = pytest.mark.skipif(torch.cuda.is_available(), reason="checks a machine without CUDA")


@no_cuda
def test_auto_resolves_to_the_cpu_without_cuda():
    assert resolve_device("auto", "train.device") == torch.device("cpu")
    assert resolve_device("cpu", "train.device") == torch.device("cpu")


@no_cuda
def test_cuda_without_one_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"'train\.device' = 'cuda'.*allowed 'cpu', or 'auto'"):
        resolve_device("cuda", "train.device")


def test_an_unknown_device_name_is_refused():
    with pytest.raises(ConfigError, match=r"'infer\.device' = 'tpu'.*\['cpu', 'cuda', 'auto'\]"):
        resolve_device("tpu", "infer.device")


@no_cuda
def test_training_on_cuda_without_one_is_refused_before_any_work(tmp_path):
    with pytest.raises(ConfigError, match=r"'train\.device' = 'cuda'"):
        train(compose_smoke("train.device=cuda"), tmp_path / "run")
    assert not (tmp_path / "run").exists()  # nothing written


def test_the_train_config_checks_the_name():
    with pytest.raises(ConfigError, match=r"train\.device"):
        train(compose_smoke("train.device=gpu"), None)


def test_the_cpu_block_is_no_mode_and_copies_nothing():
    with on_device("cpu"):
        assert torch.zeros(1).device.type == "cpu"
    x = torch.zeros(2)
    saved = to_cpu({"a": [x, (x, 1)], "b": "text"})
    assert saved["a"][0] is x and saved["a"][1][0] is x and saved["b"] == "text"


def test_the_engine_is_on_its_device():
    game = StagHunt.from_config(compose_smoke(), num_envs=3, device="cpu")
    obs = game.reset(0)
    assert game.device == torch.device("cpu") and obs["glimpse"].device.type == "cpu"


def test_a_model_trained_on_the_cpu_loads_anywhere(tmp_path):
    run = tmp_path / "run"
    train(compose_smoke("train.total_steps=1024", "train.eval_episodes=4"), run)
    for name in (rundir.MODEL, rundir.CHECKPOINT):  # map_location: no tensor is tied to the saving machine
        saved = torch.load(run / name, weights_only=name == rundir.MODEL, map_location="meta")
        tensors = [v for v in saved["agent"].values() if isinstance(v, torch.Tensor)]
        assert tensors and all(t.device.type == "meta" for t in tensors)
    agent, _ = load_agent(run, torch.device("cpu"))
    assert agent.move.weight.device.type == "cpu"
