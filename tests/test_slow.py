"""Long checks (``pytest -m slow``; .ci/run runs them after the fast suite)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def _bench(module: str, *args: str) -> tuple[subprocess.CompletedProcess, dict]:
    """``python -m bench.<module> *args`` (its ``--out`` among them): the finished process and the
    figures it wrote."""
    out = Path(args[args.index("--out") + 1])
    done = subprocess.run(
        [sys.executable, "-m", f"bench.{module}", *args], cwd=ROOT, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr
    return done, json.loads(out.read_text())


def test_bench_env_writes_its_figures(tmp_path):
    _, figures = _bench("env", "--repeats", "1", "--out", str(tmp_path / "env.json"))
    assert set(figures["steps_per_s"]) == {
        "engine_1",
        "engine_64",
        "engine_256",
        "engine_256_prior",
        "sync_vector_64",
        "engine_256_2threads",
    }
    assert all(v > 0 for v in figures["steps_per_s"].values())
    assert figures["ratio_engine_256_vs_sync"] == pytest.approx(
        figures["steps_per_s"]["engine_256"] / figures["steps_per_s"]["sync_vector_64"]
    )


def test_baselines_at_their_default_budget(tmp_path):
    run = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "cogmodel.baselines", f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout.strip().splitlines()[-1])
    saved = json.loads((run / "baselines.json").read_text())
    assert all(saved[k]["episodes"] == 10000 for k in saved)
    assert printed["oracle"] > printed["blind_stag"] > printed["blind_plant"]
    assert saved["oracle"]["rate_stag_alone"] == 0.0
    # With p_stag = 0.8 the oracle and blind_stag catch the stag together equally often;
    # blind_stag's extra losses are the hunts alone against a forager.
    assert saved["oracle"]["rate_stag_together"] == saved["blind_stag"]["rate_stag_together"]
    assert saved["blind_stag"]["rate_stag_alone"] == pytest.approx(0.2, abs=0.02)


def test_bench_train_writes_its_figures(tmp_path):
    _, figures = _bench(
        "train",
        *("--repeats", "1", "--updates", "3", "--out", str(tmp_path / "train.json")),
        *("train.num_envs=16", "train.rollout_steps=8", "train.eval_episodes=16"),
    )
    assert len(figures["repeats"]["ours"]) == 2 and len(figures["repeats"]["cleanrl_reference"]) == 1
    assert len(figures["repeats"]["sb3_recurrent_ppo"]) == 1  # one RecurrentPPO iteration at its defaults
    assert all(v > 0 for v in figures["steps_per_s"].values())
    assert figures["ratio_ours_vs_reference"] == pytest.approx(
        figures["steps_per_s"]["ours"] / figures["steps_per_s"]["cleanrl_reference"]
    )
    assert figures["ratio_ours_vs_sb3"] == pytest.approx(
        figures["steps_per_s"]["ours"] / figures["steps_per_s"]["sb3_recurrent_ppo"]
    )
    assert figures["config"]["num_envs"] == 16


def test_bench_phases_writes_its_figures(tmp_path):
    _, figures = _bench(
        "phases",
        *("--updates", "4", "--out", str(tmp_path / "phases.json")),
        *("train.num_envs=16", "train.eval_episodes=16", "train.eval_every=2"),
    )
    phases = figures["phases"]
    assert figures["updates"] == 1  # the first (warm-up) and those with an evaluation (2 and 4) left out
    assert phases["backward"]["ms"] > 0 and phases["engine step"]["ms"] >= phases["glimpse"]["ms"] > 0
    assert phases["evaluation"]["each_s"] > 0
    top = [p for p in phases if p not in ("glimpse", "evaluation")]
    assert sum(phases[p]["share"] for p in top) == pytest.approx(1.0, abs=0.01)


def test_bench_device_writes_its_cpu_figures(tmp_path):
    done, figures = _bench(
        "device",
        *("--sizes", "8", "16", "--repeats", "1", "--updates", "2", "--eval-episodes", "4"),
        *("--out", str(tmp_path / "device.json"), "train.rollout_steps=4"),
    )
    assert set(figures["steps_per_s"]) >= {"cpu_8", "cpu_16"}
    assert all(v > 0 for v in figures["steps_per_s"].values())
    if figures["accelerator"] is None:  # no CUDA here: the accelerator part is skipped, saying so
        assert "accelerator part is skipped" in done.stderr
        assert figures["ratio_cuda_vs_cpu"] == {} and figures["ratio_cuda_vs_cpu_at_16"] is None
    else:
        assert figures["ratio_cuda_vs_cpu_at_16"] > 0
