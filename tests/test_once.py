"""Each app's check runs once: the Hydra callback keeps its result for the app, which takes it
instead of checking again (cogmodel/callback.py, cogmodel/checked.py)."""

import copy

from omegaconf import open_dict, read_write

from cogmodel import checked
from cogmodel.callback import CheckConfig

from conftest import compose_config


def _job(config):
    """The config Hydra's run_job gives the app: the composed one without its hydra node."""
    cfg = copy.deepcopy(config)
    with read_write(cfg), open_dict(cfg):
        del cfg["hydra"]
    return cfg


def _refuse(*_):
    raise AssertionError("checked again")


def test_a_run_takes_the_callbacks_result_once_and_any_other_config_checks_itself(tmp_path):
    config = compose_config([f"hydra.run.dir={tmp_path / 'run'}"], "baselines", return_hydra_config=True)
    CheckConfig().on_run_start(config, "baselines")
    cfg = _job(config)
    play = checked.once("baselines", cfg, _refuse, _refuse)  # a single run's directory was just checked
    assert play.episodes == cfg.episodes
    assert checked.once("baselines", cfg, lambda: "checked here") == "checked here"  # taken once
    other = _job(compose_config(["episodes=7", f"hydra.run.dir={tmp_path / 'run'}"], "baselines", True))
    assert checked.once("baselines", other, lambda: "checked here") == "checked here"


def test_a_multirun_jobs_result_is_taken_with_its_run_directory_checked_again():
    cfg = compose_config([], "baselines")
    checked.record("baselines", cfg, "result", guarded=False)
    guarded = []
    assert checked.once("baselines", cfg, _refuse, guarded.append) == "result"
    assert guarded == ["result"]
    checked.forget()
