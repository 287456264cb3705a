"""The resource checks read what a multirun job gets: under hydra/launcher=submitit_slurm,
train.threads against hydra.launcher.cpus_per_task and the memory estimate against
hydra.launcher.mem_gb (the job runs on a node that gives it those); under any other launcher,
or where those keys are unset, against this machine, as a single run is."""

import contextlib
import os

import pytest
from hydra import initialize_config_dir
from omegaconf import open_dict

from cogmodel import memory
from cogmodel.callback import CheckConfig, slurm_request
from cogmodel.schema import CONF_DIR, ConfigError
from cogmodel.train.check import check_train

from conftest import compose_config

SLURM = "hydra/launcher=submitit_slurm"
BIG = "train.rollout_steps=4096"  # about 1.64 GiB of rollout buffers (memory.memory_needed)


@pytest.fixture
def two_cores(monkeypatch):
    """This machine as a 2-core login node, whatever it is."""
    monkeypatch.setattr(os, "cpu_count", lambda: 2)


def _check(overrides):
    """check_train of a job composed with its hydra node, under the request its launcher makes,
    as the callback runs it (the app gets the config less its hydra node)."""
    cfg = compose_config(overrides, return_hydra_config=True)
    request = slurm_request(cfg)
    task = compose_config([o for o in overrides if not o.startswith(("hydra", "hydra/"))])
    with memory.job_gets(request) if request else contextlib.nullcontext():
        return check_train(task), request


def test_a_slurm_job_s_threads_are_checked_against_its_cpus_per_task(two_cores):
    # 4 threads on a 2-core login node: the Slurm job gets 4 cores, so they are allowed
    run, request = _check([SLURM, "hydra.launcher.cpus_per_task=4", "train.threads=4"])
    assert request == {"cpus_per_task": 4} and run.train.threads == 4
    with pytest.raises(ConfigError) as refused:
        _check([SLURM, "hydra.launcher.cpus_per_task=2", "train.threads=4"])
    assert str(refused.value) == (
        "config key 'train.threads' = 4 is invalid: allowed at most hydra.launcher.cpus_per_task = 2 "
        "(the cores each Slurm job gets)"
    )


@pytest.mark.parametrize(
    "launcher",
    [[], ["hydra/launcher=joblib"], ["hydra/launcher=submitit_local", "hydra.launcher.cpus_per_task=4"], [SLURM]],
)
def test_other_launchers_and_an_unset_cpus_per_task_check_threads_against_this_machine(two_cores, launcher):
    with pytest.raises(ConfigError) as refused:
        _check([*launcher, "train.threads=4"])
    assert slurm_request(compose_config(launcher, return_hydra_config=True)) == {}
    assert str(refused.value) == "config key 'train.threads' = 4 is invalid: allowed an integer >= 1 and <= 2"


def test_a_slurm_job_s_memory_is_checked_against_its_mem_gb(monkeypatch):
    monkeypatch.setattr(memory, "machine_bytes", lambda: 1000 * memory.GIB)  # a login node of any size
    run, _ = _check([SLURM, "hydra.launcher.mem_gb=2", BIG])
    assert run.train.rollout_steps == 4096
    with pytest.raises(ConfigError) as refused:
        _check([SLURM, "hydra.launcher.mem_gb=1", BIG])
    message = str(refused.value)
    assert message.startswith("config key(s) train.rollout_steps, train.num_envs, env.width, env.height, cog.n_scales ")
    assert message.endswith(
        "more than hydra.launcher.mem_gb = 1 (the memory each Slurm job gets, GiB as Slurm counts GB): "
        "allowed values whose buffers fit, or a larger hydra.launcher.mem_gb"
    )
    # without mem_gb, or on another launcher, the job runs within this machine's memory
    monkeypatch.setattr(memory, "machine_bytes", lambda: memory.GIB)
    for launcher in ([SLURM], ["hydra/launcher=submitit_local", "hydra.launcher.mem_gb=8"]):
        with pytest.raises(ConfigError, match="more than this machine's 1 GiB: allowed values whose buffers fit$"):
            _check([*launcher, BIG])
    _check([SLURM, "hydra.launcher.mem_gb=8", BIG])  # the Slurm job gets 8 GiB, whatever this machine has


def test_a_bad_request_is_refused_naming_its_key():
    with pytest.raises(ConfigError, match=r"^config key 'hydra.launcher.cpus_per_task' = 0 is invalid: allowed an"):
        _check([SLURM, "hydra.launcher.cpus_per_task=0"])


def test_the_multirun_check_refuses_a_slurm_job_asking_more_threads_than_its_cores(two_cores, tmp_path):
    """Through the Hydra callback, as a multirun's submitter runs it, before any job starts."""
    overrides = [
        SLURM,
        "hydra.launcher.cpus_per_task=2",
        f"hydra.sweep.dir={tmp_path}",
        "experiment=smoke",
    ]
    config = compose_config(overrides, return_hydra_config=True)
    with open_dict(config):  # a sweep of two jobs, as a sweep config's hydra.sweeper.params sets it
        config.hydra.sweeper.params = {"train.threads": "2,4"}
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        with pytest.raises(SystemExit) as refused:
            CheckConfig().on_multirun_start(config, "train")
    assert str(refused.value).splitlines() == [
        "multirun job 1 (train.threads=4 experiment=smoke): config key 'train.threads' = 4 is invalid: "
        "allowed at most hydra.launcher.cpus_per_task = 2 (the cores each Slurm job gets)",
        "(refused before any work: nothing was written)",
    ]
    assert list(tmp_path.iterdir()) == []
