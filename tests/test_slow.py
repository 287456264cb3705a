"""Long checks (``pytest -m slow``; .ci/run runs them after the fast suite)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def test_bench_env_writes_its_figures(tmp_path):
    out = tmp_path / "env.json"
    done = subprocess.run([sys.executable, "-m", "bench.env", "--repeats", "1", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    figures = json.loads(out.read_text())
    assert set(figures["steps_per_s"]) == {"engine_1", "engine_64", "engine_256", "sync_vector_64",
                                           "engine_256_2threads"}
    assert all(v > 0 for v in figures["steps_per_s"].values())
    assert figures["ratio_engine_256_vs_sync"] == pytest.approx(
        figures["steps_per_s"]["engine_256"] / figures["steps_per_s"]["sync_vector_64"])


def test_main_job_at_its_default_budget(tmp_path):
    run = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "cogmodel.baselines", f"hydra.run.dir={run}"],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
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
