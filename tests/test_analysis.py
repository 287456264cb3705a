"""The analysis on synthetic data with known answers, and loading real run layouts."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from scipy import stats

from analysis.aggregate import across_seeds, bin_column, long_distances, mix_entropy
from analysis.load import find_runs, load, run_table
from analysis.figures import REFERENCES, learning_curves, swept
from cogmodel.policies import REFERENCE


def test_across_seeds_averages_within_a_seed_first():
    # seed 0 has three steps averaging 1, seed 1 one step of 2, seed 2 two steps averaging 3:
    # pooling steps would give 11/6; seeds as units give 2.
    df = pd.DataFrame({"seed": [0, 0, 0, 1, 2, 2], "x": [0.0, 1.0, 2.0, 2.0, 2.5, 3.5]})
    out = across_seeds(df.assign(g="a"), ["g"], "x").iloc[0]
    assert out["mean"] == pytest.approx(2.0) and out["n"] == 3 and out["sd"] == pytest.approx(1.0)
    half = stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3)
    assert half == pytest.approx(2.484, abs=1e-3)
    assert (out.ci_low, out.ci_high) == (pytest.approx(2 - half), pytest.approx(2 + half))


def test_across_seeds_splits_by_group_and_one_seed_has_no_interval():
    df = pd.DataFrame({"seed": [0, 1, 0, 0], "partner_policy": ["stag", "stag", "plant", "plant"],
                       "d": [1.0, 3.0, 5.0, 7.0]})
    out = across_seeds(df, ["partner_policy"], "d").set_index("partner_policy")
    assert out.loc["stag", "mean"] == 2.0 and out.loc["stag", "n"] == 2
    assert out.loc["plant", "mean"] == 6.0 and out.loc["plant", "n"] == 1 and np.isnan(out.loc["plant", "ci_low"])
    with pytest.raises(KeyError, match="nope"):
        across_seeds(df, ["nope"], "d")


def test_bin_column_gives_bin_centres():
    df = pd.DataFrame({"h": [0.0, 0.1, 0.49, 0.5, 0.99, 1.0]})
    out = bin_column(df, "h", 2)
    assert out.h_bin.tolist() == [0.25, 0.25, 0.25, 0.75, 0.75, 0.75]  # the maximum falls in the last bin
    edges = bin_column(df, "h", np.array([0.0, 0.2, 1.0]), "b")
    assert edges.b.tolist() == [0.1, 0.1, 0.6, 0.6, 0.6, 0.6]


def test_mix_entropy_in_nats():
    df = pd.DataFrame({"env.partner_mix.stag": [0.5, 1.0, 0.8], "env.partner_mix.plant": [0.5, 0.0, 0.2]})
    h = mix_entropy(df)
    assert h.tolist() == pytest.approx([math.log(2), 0.0, -(0.8 * math.log(0.8) + 0.2 * math.log(0.2))])


def test_long_distances_names_the_objects():
    steps = pd.DataFrame({"seed": [0], "dist_stag_deg": [1.0], "dist_plant_deg": [2.0], "dist_a_deg": [3.0],
                          "dist_b_deg": [4.0]})
    out = long_distances(steps).set_index("object").distance_deg.to_dict()
    assert out == {"stag": 1.0, "plant nearest B": 2.0, "agent A": 3.0, "agent B": 4.0}


def _fake_run(path, seed, rho, returns):
    path.mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"seed": seed, "cog": {"rho_ocular": rho}, "env": {"partner_mix": {"stag": 0.8}},
                                     "train": {"total_steps": 100, "progress": False}}), path / "config.yaml")
    pd.DataFrame({"env_steps": [50, 100], "return_100": returns}).to_parquet(path / "metrics.parquet")


def test_loads_multirun_and_single_run_layouts(tmp_path):
    sweep = tmp_path / "multirun" / "train" / "2026-12-14_01-00-00"
    _fake_run(sweep / "0", 0, 0.01, [0.0, 1.0])
    _fake_run(sweep / "1", 1, 0.05, [0.5, 2.0])
    (sweep / "multirun.yaml").write_text("hydra: {}\n")  # Hydra's own files are not runs
    _fake_run(tmp_path / "runs" / "train" / "x", 2, 0.01, [1.0, 3.0])
    (tmp_path / "runs" / "baselines" / "y").mkdir(parents=True)  # a baselines run: no metrics
    (tmp_path / "runs" / "baselines" / "y" / "config.yaml").write_text("seed: 0\n")
    roots = [tmp_path / "multirun", tmp_path / "runs"]
    assert len(find_runs(roots)) == 3
    assert find_runs([tmp_path, sweep]) == find_runs(roots)  # nested roots find each run once
    metrics = load(roots, "metrics")
    assert len(metrics) == 6 and {"run", "seed", "cog.rho_ocular", "env.partner_mix.stag", "train.total_steps"} <= set(
        metrics.columns)
    by_rho = metrics[metrics.env_steps == 100].groupby("cog.rho_ocular").return_100.mean().to_dict()
    assert by_rho == {0.01: 2.0, 0.05: 2.0}
    assert swept(run_table(find_runs(roots))) == ["cog.rho_ocular"]
    assert load(roots, "steps").empty  # nothing evaluated yet
    with pytest.raises(FileNotFoundError, match="does not exist"):
        find_runs([tmp_path / "nowhere"])


def test_learning_curves_draw_every_reference_policy_in_its_own_style():
    assert set(REFERENCES) == set(REFERENCE)
    assert len({str(style) for style in REFERENCES.values()}) == len(REFERENCES)  # told apart in the legend
    metrics = pd.DataFrame({"run": "r", "seed": 0, "env_steps": np.arange(5) * 100, "return_100": np.arange(5.0)})
    runs = pd.DataFrame({"run": ["r"], "seed": [0], **{f"references.{name}.mean_return": [1.0 + k]
                                                       for k, name in enumerate(REFERENCE)}})
    fig = learning_curves(metrics, runs)
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    plt.close(fig)
    assert set(REFERENCE) <= set(lines)
    assert lines["observer"].get_ydata()[0] == pytest.approx(1.0 + list(REFERENCE).index("observer"))
