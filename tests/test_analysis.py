"""The analysis on synthetic data with known answers, and loading real run layouts."""

import math
import shutil

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from scipy import stats

from analysis.__main__ import main as analysis_app
from analysis.aggregate import across_runs, bin_column, long_distances, mix_entropy
from analysis.draw import people_steps
from analysis.figures import (
    REFERENCE_LINES,
    figure2_entropy,
    figure2_ideal,
    gaze_heatmap,
    has_reading,
    learning_curves,
    swept,
)
from analysis.film import Film, choose_films, person_films, replay, replay_person
from analysis.load import load, run_table
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.evaluate.people import find_sessions
from cogmodel.references import REFERENCE_PLAYERS
from cogmodel.rundir import find_runs
from cogmodel.schema import CONF_DIR
from cogmodel.train.loop import train

from conftest import compose_smoke
from people import write_session

EVAL_SEED = OmegaConf.load(CONF_DIR / "evaluate.yaml").seed  # the boards the analysis app films


def test_across_runs_averages_within_a_run_first():
    # run 0 has three steps averaging 1, run 1 one step of 2, run 2 two steps averaging 3:
    # pooling steps would give 11/6; runs as units give 2.
    df = pd.DataFrame({"run": [0, 0, 0, 1, 2, 2], "x": [0.0, 1.0, 2.0, 2.0, 2.5, 3.5]})
    out = across_runs(df.assign(g="a"), ["g"], "x").iloc[0]
    assert out["mean"] == pytest.approx(2.0) and out["n"] == 3 and out["sd"] == pytest.approx(1.0)
    half = stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3)
    assert half == pytest.approx(2.484, abs=1e-3)
    assert (out.ci_low, out.ci_high) == (pytest.approx(2 - half), pytest.approx(2 + half))


def test_across_runs_splits_by_group_and_one_run_has_no_interval():
    df = pd.DataFrame(
        {"run": [0, 1, 0, 0], "partner_policy": ["stag", "stag", "plant", "plant"], "d": [1.0, 3.0, 5.0, 7.0]}
    )
    out = across_runs(df, ["partner_policy"], "d").set_index("partner_policy")
    assert out.loc["stag", "mean"] == 2.0 and out.loc["stag", "n"] == 2
    assert out.loc["plant", "mean"] == 6.0 and out.loc["plant", "n"] == 1 and np.isnan(out.loc["plant", "ci_low"])
    with pytest.raises(KeyError, match="nope"):
        across_runs(df, ["nope"], "d")


def test_bin_column_gives_bin_centres():
    df = pd.DataFrame({"h": [0.0, 0.1, 0.49, 0.5, 0.99, 1.0]})
    out = bin_column(df, "h", 2)
    assert out.h_bin.tolist() == [0.25, 0.25, 0.25, 0.75, 0.75, 0.75]  # the maximum falls in the last bin
    edges = bin_column(df, "h", np.array([0.0, 0.2, 1.0]), "b")
    assert edges.b.tolist() == [0.1, 0.1, 0.6, 0.6, 0.6, 0.6]
    # An entropy of 0 under one policy of A, as float rounding leaves it, is one bin at 0
    noise = bin_column(pd.DataFrame({"h": [-2e-16, 0.0, 2.8e-17, 2e-16]}), "h", 8)
    assert noise.h_bin.tolist() == [0.0] * 4


def test_mix_entropy_in_nats():
    df = pd.DataFrame({"env.partner_mix.stag": [0.5, 1.0, 0.8], "env.partner_mix.plant": [0.5, 0.0, 0.2]})
    h = mix_entropy(df)
    assert h.tolist() == pytest.approx([math.log(2), 0.0, -(0.8 * math.log(0.8) + 0.2 * math.log(0.2))])


def test_long_distances_names_the_objects():
    steps = pd.DataFrame(
        {"seed": [0], "dist_stag_deg": [1.0], "dist_plant_deg": [2.0], "dist_a_deg": [3.0], "dist_b_deg": [4.0]}
    )
    out = long_distances(steps).set_index("object").distance_deg.to_dict()
    assert out == {"stag": 1.0, "plant nearest B": 2.0, "agent A": 3.0, "agent B": 4.0}


def _fake_run(path, seed, rho, returns):
    path.mkdir(parents=True)
    OmegaConf.save(
        OmegaConf.create(
            {
                "seed": seed,
                "cog": {"rho_ocular": rho},
                "env": {"partner_mix": {"stag": 0.8}},
                "train": {"total_steps": 100, "progress": False},
            }
        ),
        path / "config.yaml",
    )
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
        metrics.columns
    )
    by_rho = metrics[metrics.env_steps == 100].groupby("cog.rho_ocular").return_100.mean().to_dict()
    assert by_rho == {0.01: 2.0, 0.05: 2.0}
    assert swept(run_table(find_runs(roots))) == ["cog.rho_ocular"]
    assert load(roots, "steps").empty  # nothing evaluated yet
    with pytest.raises(FileNotFoundError, match="does not exist"):
        find_runs([tmp_path / "nowhere"])


def test_learning_curves_draw_every_reference_policy_in_its_own_style():
    assert set(REFERENCE_LINES) == set(REFERENCE_PLAYERS)
    assert len({str(style) for style in REFERENCE_LINES.values()}) == len(REFERENCE_LINES)  # told apart in the legend
    metrics = pd.DataFrame({"run": "r", "seed": 0, "env_steps": np.arange(5) * 100, "return_100": np.arange(5.0)})
    runs = pd.DataFrame(
        {
            "run": ["r"],
            "seed": [0],
            **{f"references.{name}.mean_return": [1.0 + k] for k, name in enumerate(REFERENCE_PLAYERS)},
        }
    )
    fig = learning_curves(metrics, runs)
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    plt.close(fig)
    assert set(REFERENCE_PLAYERS) <= set(lines)
    assert lines["observer"].get_ydata()[0] == pytest.approx(1.0 + list(REFERENCE_PLAYERS).index("observer"))


@pytest.fixture(scope="module")
def trained(tmp_path_factory, smoke_runs):
    """One smoke-trained run (A's mix stag 0.8, plant 0.2) in a directory of runs."""
    return smoke_runs.copy("specialist_0", tmp_path_factory.mktemp("runs") / "0")


def _policy_on_board(run, board: int) -> str:
    """A's policy on evaluation board ``board``, from a one-game engine (the search resets batches)."""
    game = StagHunt.from_config(OmegaConf.load(run / "config.yaml"), 1, autoreset=False)
    game.reset(EVAL_SEED + board)
    return game.partner_names[int(game.partner_policy[0])]


def test_film_boards_are_the_first_on_which_a_follows_each_policy(trained):
    films = choose_films(trained, EVAL_SEED)
    assert [f.choice for f in films] == ["--film-policy stag", "--film-policy plant"]  # the mix's order
    for film, policy in zip(films, ("stag", "plant")):
        assert _policy_on_board(trained, film.board) == policy
        assert all(_policy_on_board(trained, j) != policy for j in range(film.board))  # the first such board
        frames = replay(trained, seed=EVAL_SEED + film.board)
        assert {f["partner"] for f in frames} == {policy}  # the episode played is one where A follows it
    assert choose_films(trained, EVAL_SEED, ["plant"]) == films[1:]
    # the two first boards differ, so the later one lies past board 0: a search that stops short misses it
    late = max(films, key=lambda f: f.board)
    name = late.choice.split()[-1]
    with pytest.raises(
        ValueError,
        match=rf"--film-policy = '{name}' is invalid: A follows it on none of the "
        rf"first {late.board} evaluation boards",
    ):
        choose_films(trained, EVAL_SEED, [name], limit=late.board)
    assert choose_films(trained, EVAL_SEED, [name], limit=late.board + 1) == [late]
    # explicit boards replace the default policies, or follow the policies named
    assert choose_films(trained, EVAL_SEED, episodes=[3, 0]) == [
        Film("--film-episode 3", 3),
        Film("--film-episode 0", 0),
    ]
    assert choose_films(trained, EVAL_SEED, ["stag"], [7]) == [films[0], Film("--film-episode 7", 7)]


@pytest.mark.slow  # about 17 s: the analysis app's process, three films
def test_analysis_app_films_a_stag_and_a_plant_episode_or_the_boards_asked(trained, tmp_path):
    out = tmp_path / "default"
    analysis_app([str(trained.parent), "--out", str(out), "--episodes", "16"])
    assert {"film_strip.png", "film_strip.pdf", "film.gif", "film.csv"} <= {p.name for p in out.iterdir()}
    table = pd.read_csv(out / "film.csv")
    assert table.choice.tolist() == ["--film-policy stag", "--film-policy plant"]
    assert table.partner_policy.tolist() == ["stag", "plant"]
    assert [_policy_on_board(trained, j) for j in table.board] == ["stag", "plant"]
    assert (table.board_seed == EVAL_SEED + table.board).all() and (table.run == str(trained)).all()
    assert (table.length >= 1).all() and set(table.outcome) <= set(OUTCOMES[1:])

    out = tmp_path / "chosen"
    analysis_app(
        [
            str(trained.parent),
            "--out",
            str(out),
            "--film-episode",
            "5",
            "--film-policy",
            "plant",
            "--film-run",
            str(trained),
        ]
    )
    table = pd.read_csv(out / "film.csv")
    assert table.choice.tolist() == ["--film-policy plant", "--film-episode 5"]
    assert table.board.tolist()[1] == 5 and table.partner_policy.tolist() == ["plant", _policy_on_board(trained, 5)]
    assert (out / "film_strip.png").stat().st_size > 0


def test_analysis_app_refuses_bad_film_options_before_any_work(trained, tmp_path):
    # a copy of the run whose A never forages, not yet evaluated: a refusal must leave it so
    stag_only = tmp_path / "runs" / "stag_only"
    stag_only.mkdir(parents=True)
    for name in ("model.pt", "metrics.parquet"):
        shutil.copy(trained / name, stag_only / name)
    cfg = OmegaConf.load(trained / "config.yaml")
    cfg.env.partner_mix = {"stag": 1.0, "plant": 0.0}
    OmegaConf.save(cfg, stag_only / "config.yaml")
    out = tmp_path / "figures"
    refused = {
        ("--film-episode", "-1"): r"--film-episode = -1 is invalid: allowed a board index >= 0",
        ("--film-policy", "hunt"): r"--film-policy = 'hunt' is invalid: it is not a policy in the env.partner_mix "
        r"of the film run .*stag_only \(stag: 1, plant: 0\); allowed one of \['stag'\]",
        ("--film-policy", "stag", "plant"): r"--film-policy = 'plant' is invalid: A follows it with probability 0 "
        r"in the env.partner_mix .*; allowed one of \['stag'\]",
        ("--film-run", str(trained)): r"--film-run = '.*' is invalid: allowed one of the trained runs \(directories "
        r"with model.pt\) under .*: \['.*stag_only'\]",
    }
    for options, message in refused.items():
        with pytest.raises(SystemExit, match=message):
            analysis_app([str(stag_only.parent), "--out", str(out), "--episodes", "16", *options])
    assert not out.exists() and not (stag_only / "evaluation.json").exists()
    _fake_run(tmp_path / "untrained" / "r", 0, 0.01, [0.0, 1.0])  # metrics but no model
    with pytest.raises(
        SystemExit,
        match=r"--film-policy, --film-episode and --film-run choose what to film, but no "
        r"run under .*untrained holds a trained model \(model.pt\)",
    ):
        analysis_app([str(tmp_path / "untrained"), "--out", str(out), "--film-episode", "0"])
    assert not out.exists()
    assert choose_films(stag_only, EVAL_SEED) == choose_films(stag_only, EVAL_SEED, ["stag"])  # plant is left out


# ---- people beside agents ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def play_dir(tmp_path_factory):
    """Person sessions at the default game: p01's 6 games, and p02's 4 with game 1 broken off."""
    root = tmp_path_factory.mktemp("play")
    write_session(root, "p01", "s1", compose_smoke(), episodes=6, seed=EVAL_SEED)
    write_session(root, "p02", "s1", compose_smoke(), episodes=4, seed=EVAL_SEED + 100, interrupt=(1, 3))
    return root


def test_figure2_reads_the_ideal_observer_for_people_who_have_no_intent_head(play_dir):
    steps = load([play_dir], "steps")
    assert "intent_entropy" not in steps.columns and not has_reading(steps, "intent_entropy")
    people = people_steps(steps, find_sessions([play_dir]))
    assert not people.interrupted.any() and set(people.run) == {"p01", "p02"}  # a person is the unit
    # an agent's rows with an intent head and a person's without, in one table: each figure reads its own
    agent = people.assign(run="agent", intent_entropy=people.ideal_entropy + 0.1, group="agents")
    both = pd.concat([agent, people.assign(group="people")], ignore_index=True)
    assert has_reading(both, "intent_entropy") and both.intent_entropy.isna().any()
    fig = figure2_entropy(both)
    plt.close(fig)
    fig = figure2_ideal(both, rows="group")
    titles = [ax.get_title() for ax in fig.axes]
    plt.close(fig)
    assert titles == [
        "(a) agents: A follows the plant policy",
        "(b) agents: A follows the stag policy",
        "(c) people: A follows the plant policy",
        "(d) people: A follows the stag policy",
    ]


def test_six_policies_wrap_into_rows_of_three_panels(play_dir):
    steps = load([play_dir], "steps")
    six = ["plant", "stag", "switcher", "hesitant", "follower", "noisy"]
    steps = steps.assign(partner_policy=[six[i % 6] for i in range(len(steps))])
    for fig in (figure2_ideal(steps), gaze_heatmap(steps, 4.0, 4.0, (5, 5))):
        shown = [ax for ax in fig.axes if ax.get_visible() and ax.get_title()]
        assert [ax.get_title().split("follows the ")[1] for ax in shown] == [f"{p} policy" for p in six]
        assert fig.get_size_inches()[0] <= 3 * 5.2 + 1e-9 and len({round(ax.get_position().y0, 2) for ax in shown}) == 2
        plt.close(fig)


def test_a_person_s_game_is_filmed_from_its_records(play_dir):
    session = play_dir / "p01" / "s1"
    steps = pd.read_parquet(session / "eval_steps.parquet")
    films = person_films(session, steps)
    assert [f.choice for f in films] == [
        f"person, A follows {p}" for p in ("stag", "plant") if p in set(steps.partner_policy)
    ]
    for film in films:
        rows = steps[steps.game == film.board].sort_values("step")
        assert (rows.partner_policy == film.choice.split()[-1]).all()
        frames = replay_person(session, steps, film.board)
        assert len(frames) == len(rows) + 1 and frames[-1]["glimpse"] is None
        assert frames[-1]["outcome"] == rows.outcome.iloc[-1] and frames[0]["intent"] is None
        assert frames[0]["ideal"]["stag"] == pytest.approx(rows.ideal_p_stag.iloc[0])
    # the board the person played: the game seeded play.seed + j, which an agent's evaluation plays too
    game = StagHunt.from_config(OmegaConf.load(session / "config.yaml"), 1, autoreset=False)
    game.reset(EVAL_SEED + films[0].board)
    assert game.partner_names[int(game.partner_policy[0])] == films[0].choice.split()[-1]


@pytest.mark.slow  # about 45 s on 2 busy cores: the agent's evaluation, four films and their GIF
def test_analysis_app_draws_people_beside_an_agent(trained, play_dir, tmp_path):
    out = tmp_path / "figures"
    analysis_app([str(trained.parent), str(play_dir), "--out", str(out), "--episodes", "16"])
    names = {p.name for p in out.iterdir()}
    assert {"figure2_ideal.png", "figure2_entropy.png", "gaze_heatmap.png", "film_strip.png", "film.gif"} <= names
    film = pd.read_csv(out / "film.csv")
    assert film.run.tolist()[:2] == [str(trained)] * 2 and set(film.run[2:]) == {"p01"}  # people by participant
    by = pd.read_csv(out / "episodes_by_participant.csv")
    assert by.set_index("participant").episodes.to_dict() == {"p01": 6, "p02": 3}  # p02's broken-off game left out
    # people alone: no agent, no intent head, the same reading
    alone = tmp_path / "alone"
    analysis_app([str(play_dir), "--out", str(alone)])
    assert {"figure2_ideal.png", "gaze_heatmap.png", "film_strip.png"} <= {p.name for p in alone.iterdir()}
    assert "figure2_entropy.png" not in {p.name for p in alone.iterdir()}


@pytest.mark.slow  # a second training and the analysis app over both: 10-20 s
def test_the_gaze_figures_leave_out_runs_whose_gaze_is_pinned(trained, tmp_path, monkeypatch):
    """Beside a pinned-gaze run (agent.gaze=centre), Figure 2 and the heat-map read the learned
    run's steps alone, and the tables of runs and episodes hold both."""
    from analysis import figures

    root = tmp_path / "runs"
    shutil.copytree(trained, root / "learned")
    train(compose_smoke("seed=0", "train.eval_episodes=16", "agent.gaze=centre"), root / "pinned")
    read = {}

    def spy(name):
        drawn = getattr(figures, name)

        def spied(steps, *args, **kwargs):
            read[name] = steps
            return drawn(steps, *args, **kwargs)

        return spied

    for name in ("figure2_entropy", "figure2_mix", "gaze_heatmap"):
        monkeypatch.setattr(figures, name, spy(name))
    out = tmp_path / "figures"
    analysis_app([str(root), "--out", str(out), "--episodes", "16"])
    assert set(read) == {"figure2_entropy", "figure2_mix", "gaze_heatmap"}
    assert all(set(steps.run) == {str(root / "learned")} for steps in read.values())
    assert set(pd.read_csv(out / "episodes_by_run.csv").run) == {str(root / "learned"), str(root / "pinned")}
