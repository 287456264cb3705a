"""The amortization gap (analysis/gap.py): an amortized run against specialists grouped by point."""

import json
import shutil

import pandas as pd
import pytest

from analysis import gap
from cogmodel.infer.summaries import discrepancy, statistics
from cogmodel.infer.target import read_target
from cogmodel.train.loop import train

from conftest import compose_config

EPISODES = 16
SHARP = {"rho_ocular": 0.0, "rho_smear": 0.0, "fixation_ms": 100.0, "p_stag": 1.0}


def _smoke(*overrides: str) -> list[str]:
    return ["+experiment@_global_=smoke", f"train.eval_episodes={EPISODES}", "train.total_steps=2048", *overrides]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A smoke amortized run and two smoke specialists at each of two points of its prior."""
    root = tmp_path_factory.mktemp("gap")
    train(compose_config(["experiment=amortized", *_smoke()]), root / "amortized")
    for point in ("default", "sharp_fast"):
        for seed in (0, 1):
            train(
                compose_config([f"+point={point}", f"seed={seed}", *_smoke()]), root / "specialists" / f"{point}_{seed}"
            )
    return root


def _stats(run_dir):
    steps, episodes = read_target(run_dir / "eval_steps.parquet")
    return statistics(steps, episodes), episodes["return"].mean()


@pytest.mark.slow  # about 18 s: an amortized agent and two specialists trained, then the gap
def test_the_gap_compares_the_amortized_agent_at_each_specialists_point(runs, capsys):
    out = runs / "out"
    gap.main([str(runs / "amortized"), str(runs / "specialists"), "--out", str(out), "--episodes", str(EPISODES)])
    table = pd.read_csv(out / "gap.csv")
    assert len(table) == 2 and (table.specialists == 2).all()
    sharp = table.set_index("point").loc["rho_ocular-0.0_rho_smear-0.0_fixation_ms-100.0_p_stag-1.0"]
    at = runs / "amortized" / "points" / sharp.name  # where cogmodel.evaluate puts that point
    model, model_return = _stats(at)
    specs = [_stats(runs / "specialists" / f"sharp_fast_{s}") for s in (0, 1)]
    assert sharp.amortized_return == pytest.approx(model_return)
    assert sharp.specialist_return == pytest.approx((specs[0][1] + specs[1][1]) / 2)
    assert sharp.return_gap == pytest.approx(sharp.specialist_return - model_return)
    assert sharp.disc_amortized == pytest.approx(
        (discrepancy(model, specs[0][0]) + discrepancy(model, specs[1][0])) / 2
    )
    seeds = (discrepancy(specs[0][0], specs[1][0]) + discrepancy(specs[1][0], specs[0][0])) / 2
    assert sharp.disc_seeds == pytest.approx(seeds)
    assert sharp.ratio == pytest.approx(sharp.disc_amortized / seeds)
    assert sharp.ratio_ok == (sharp.ratio <= gap.RATIO_GOAL) and sharp.return_ok == (
        sharp.return_gap <= gap.RETURN_GOAL
    )
    assert all(sharp[k] == v for k, v in SHARP.items())
    episodes = pd.read_parquet(at / "eval_episodes.parquet")
    assert (episodes.partner_policy == "stag").all() and len(episodes) == EPISODES
    made = json.loads((out / "gap.json").read_text())
    assert made["settings"]["episodes"] == EPISODES and len(made["specialists"]) == 4
    assert "ratio" in capsys.readouterr().out
    # The same runs and settings again: reused evaluations, the same table.
    gap.main([str(runs / "amortized"), str(runs / "specialists"), "--out", str(out), "--episodes", str(EPISODES)])
    pd.testing.assert_frame_equal(pd.read_csv(out / "gap.csv"), table)
    # Other specialists into the same directory: refused, then allowed with --replace.
    one_point = [str(runs / "specialists" / f"default_{s}") for s in (0, 1)]
    with pytest.raises(SystemExit, match="holds the gap of other runs"):
        gap.main([str(runs / "amortized"), *one_point, "--out", str(out), "--episodes", str(EPISODES)])
    gap.main([str(runs / "amortized"), *one_point, "--out", str(out), "--episodes", str(EPISODES), "--replace"])
    assert len(pd.read_csv(out / "gap.csv")) == 1


@pytest.mark.slow  # the same trained runs as the test above
def test_a_point_with_one_specialist_or_outside_the_prior_is_refused_before_any_evaluation(runs, tmp_path):
    lone = runs / "specialists" / "default_0"
    with pytest.raises(SystemExit, match="single specialist .*at least two"):
        gap.main([str(runs / "amortized"), str(lone), "--out", str(tmp_path / "a")])
    outside = tmp_path / "outside"
    train(compose_config(_smoke("cog.rho_ocular=0.5")), outside)
    with pytest.raises(SystemExit, match=r"rho_ocular = 0.5 not in \[0.0, 0.1\]"):
        gap.main([str(runs / "amortized"), str(outside), str(lone), "--out", str(tmp_path / "b")])
    with pytest.raises(SystemExit, match="trained over a prior, not at one point"):
        gap.main(
            [
                str(runs / "amortized"),
                str(shutil.copytree(runs / "amortized", tmp_path / "another")),
                "--out",
                str(tmp_path / "d"),
            ]
        )
    with pytest.raises(SystemExit, match="not an amortized run"):
        gap.main([str(lone), str(runs / "specialists"), "--out", str(tmp_path / "c")])
    assert (
        not (tmp_path / "a").exists()
        and not (tmp_path / "b").exists()
        and not (outside / "eval_steps.parquet").exists()
    )
