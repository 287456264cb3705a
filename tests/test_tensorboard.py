"""TensorBoard scalars beside the Parquet tables (train.tensorboard): the same figures under
CleanRL's names, each update once across a crash and resume, and nothing trained differently."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from cogmodel import rundir
from cogmodel.schema import ConfigError
from cogmodel.train.loop import train
from cogmodel.train.scalars import NOT_SCALARS, TB_DIR, eval_tag, tag

from conftest import compose_smoke

EVAL_COLUMNS = (
    "mean_return",
    "se_return",
    "mean_length",
    "rate_stag_together",
    "rate_stag_alone",
    "rate_plant",
    "rate_time_limit",
)
# The names RL users look for (CleanRL's), and the gaze statistics.
EXPECTED_TAGS = (
    "charts/episodic_return",
    "charts/episodic_length",
    "charts/SPS",
    "charts/learning_rate",
    "charts/gaze_ent_coef",
    "losses/approx_kl",
    "losses/value_loss",
    "losses/policy_loss",
    "losses/entropy",
    "losses/clipfrac",
    "losses/explained_variance",
    "gaze/saccade_rate",
    "gaze/saccade_amplitude_deg",
    "eval/sampled/mean_return",
    "eval/greedy/mean_return",
)


def _scalars(run: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar TensorBoard shows for a run directory: tag -> [(step, value)], purges applied."""
    acc = EventAccumulator(str(run / TB_DIR), size_guidance={"scalars": 0})
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def _expected(run: Path) -> dict[str, list[tuple[int, float]]]:
    """The tables' figures as TensorBoard should show them: finite values, by env steps."""
    out: dict[str, list[tuple[int, float]]] = {}
    for row in pd.read_parquet(run / rundir.METRICS).to_dict("records"):
        for column, value in row.items():
            if column not in NOT_SCALARS and math.isfinite(value):
                out.setdefault(tag(column), []).append((row["env_steps"], value))
    for row in pd.read_parquet(run / rundir.EVAL).to_dict("records"):
        for column in EVAL_COLUMNS:
            out.setdefault(eval_tag(row["policy"], column), []).append((row["env_steps"], row[column]))
    return out


def _assert_same(shown: dict, expected: dict) -> None:
    assert shown.keys() == expected.keys()
    for t, points in expected.items():
        assert [s for s, _ in shown[t]] == [s for s, _ in points], t  # each step once, in order
        # TensorBoard keeps 32-bit floats
        assert [v for _, v in shown[t]] == pytest.approx([v for _, v in points], rel=1e-6, abs=1e-7), t


def _params(run: Path) -> dict:
    return torch.load(run / rundir.MODEL, weights_only=False)["agent"]


def test_bad_tensorboard_value_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="'train.tensorboard'"):
        train(compose_smoke("train.tensorboard=maybe"), tmp_path / "run")
    assert not (tmp_path / "run").exists()


@pytest.mark.slow  # two trainings and a resume, about 10 s: with the slow checks
def test_resumed_run_shows_every_update_once_and_trains_as_without_tensorboard(tmp_path, monkeypatch):
    """A crash after update 3 was logged but before its checkpoint: the resumed run logs update 3
    again, and TensorBoard shows it once; every scalar equals its table's figure; the weights
    equal an uninterrupted run's without TensorBoard."""
    train(compose_smoke("train.tensorboard=false"), tmp_path / "plain")
    assert not (tmp_path / "plain" / TB_DIR).exists()

    save, checkpoints = rundir.save, []

    def crash_at_third_checkpoint(obj, path):
        if path.name == rundir.CHECKPOINT:
            checkpoints.append(obj["update"])
            if len(checkpoints) == 3:
                raise RuntimeError("simulated crash")
        save(obj, path)

    monkeypatch.setattr(rundir, "save", crash_at_third_checkpoint)
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(compose_smoke(), tmp_path / "run")
    monkeypatch.setattr(rundir, "save", save)
    crashed = _scalars(tmp_path / "run")
    steps_per_update = 1024
    assert [s for s, _ in crashed["charts/SPS"]] == [steps_per_update * u for u in (1, 2, 3)]  # update 3 reached disk

    train(compose_smoke("train.resume=true"), tmp_path / "run")
    assert len(list((tmp_path / "run" / TB_DIR).glob("events.out.tfevents.*"))) == 2  # one file per attempt
    shown = _scalars(tmp_path / "run")
    assert set(EXPECTED_TAGS) <= shown.keys()
    _assert_same(shown, _expected(tmp_path / "run"))
    assert [s for s, _ in shown["charts/SPS"]] == [steps_per_update * u for u in (1, 2, 3, 4)]
    a, b = _params(tmp_path / "plain"), _params(tmp_path / "run")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "plain" / rundir.METRICS).drop(columns=["wall_s", "sps"]),
        pd.read_parquet(tmp_path / "run" / rundir.METRICS).drop(columns=["wall_s", "sps"]),
    )
