"""The baselines Hydra app end to end: composition, run directory, refusals."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cogmodel.baselines import run_baselines
from cogmodel.schema import ConfigError

from conftest import compose_config

ROOT = Path(__file__).resolve().parent.parent


def _app(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "cogmodel.baselines", *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def test_composed_defaults_are_the_spec_numbers():
    cfg = compose_config(config_name="baselines")
    assert cfg.env.width == 5 and cfg.env.height == 5 and cfg.env.max_steps == 30
    assert {k: p for k, p in cfg.env.partner_mix.items() if p is not None} == {"stag": 0.8, "plant": 0.2}
    assert cfg.cog.rho_ocular == 0.01 and cfg.cog.rho_smear == 0.3 and cfg.cog.fixation_ms == 200.0
    assert cfg.episodes == 10000


def test_run_baselines_orders_the_bounds():
    res = run_baselines(compose_config(["episodes=600", "num_envs=64"], "baselines"))
    assert set(res) == {"oracle", "blind_stag", "blind_plant", "observer"}
    assert all(r["episodes"] == 600 for r in res.values())
    assert res["oracle"]["mean_return"] > res["blind_stag"]["mean_return"] > res["blind_plant"]["mean_return"]
    # Reading A from its moves costs the observer only the steps it waits.
    assert res["oracle"]["mean_return"] >= res["observer"]["mean_return"] > res["blind_stag"]["mean_return"]
    assert res["oracle"]["rate_stag_alone"] == 0.0 and res["observer"]["rate_stag_alone"] == 0.0
    # A hunts with p = 0.8 and the oracle always matches A's choice.
    assert res["oracle"]["rate_stag_together"] == pytest.approx(0.8, abs=0.06)


def test_p_stag_one_makes_blind_stag_the_oracle():
    res = run_baselines(
        compose_config(["episodes=200", "env.partner_mix.stag=1.0", "env.partner_mix.plant=0.0"], "baselines")
    )
    assert res["blind_stag"]["mean_return"] == pytest.approx(res["oracle"]["mean_return"])
    assert res["oracle"]["rate_stag_together"] == 1.0
    # The observer is not told the mix: it still waits for A's moves, and pays for it.
    assert res["observer"]["mean_return"] < res["oracle"]["mean_return"]


@pytest.mark.slow  # about 13 s: three processes of the app
def test_app_writes_its_run_directory_and_refuses_to_overwrite(tmp_path):
    run = tmp_path / "run"
    done = _app(f"hydra.run.dir={run}", "episodes=300", "num_envs=32")
    assert done.returncode == 0, done.stderr
    last = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(last) == {"oracle", "blind_stag", "blind_plant", "observer"}
    saved = json.loads((run / "baselines.json").read_text())
    assert set(saved) == set(last)
    for name in last:
        assert last[name] == pytest.approx(saved[name]["mean_return"], abs=1e-4)
    assert (run / ".hydra" / "config.yaml").exists() and (run / "board.png").stat().st_size > 0
    again = _app(f"hydra.run.dir={run}", "episodes=300", "num_envs=32")
    assert again.returncode != 0 and "already holds results" in again.stderr
    assert json.loads((run / "baselines.json").read_text()) == saved


def test_same_seed_same_results_different_seed_differs():
    a = run_baselines(compose_config(["episodes=300", "seed=5"], "baselines"))
    b = run_baselines(compose_config(["episodes=300", "seed=5"], "baselines"))
    c = run_baselines(compose_config(["episodes=300", "seed=6"], "baselines"))
    assert a == b
    assert a["oracle"]["mean_return"] != c["oracle"]["mean_return"]


@pytest.mark.parametrize(
    "override, key",
    [
        ("env.partner_mix.stag=0.5", "env.partner_mix"),
        ("cog.rho_ocular=-0.1", "cog.rho_ocular"),
        ("episodes=0", "episodes"),
        ("seed=-5", "'seed'"),
    ],
)
def test_bad_config_is_refused_before_any_game(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run_baselines(compose_config([override], "baselines"))


@pytest.mark.slow  # an app process (about 5 s); tests/test_checks.py refuses every baselines key in-process
def test_app_reports_a_bad_key_and_writes_no_results(tmp_path):
    run = tmp_path / "bad"
    done = _app(f"hydra.run.dir={run}", "env.width=1")
    assert done.returncode != 0
    assert "env.width" in done.stderr and "1" in done.stderr
    assert not (run / "baselines.json").exists()
