"""The ledger of trained agents: entries kept from finished runs, never overwritten, evaluated on
the ledger's own boards; the distance between two players' mean features; the table of distances
between seeds and from the amortized agent."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from cogmodel import ledger, rundir
from cogmodel.ledger.__main__ import main
from cogmodel.train.loop import train

from conftest import SMOKE, compose_config

EPISODES = 24  # per test evaluation (the ledger's own is ledger.EPISODES)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, smoke_runs):
    """Two smoke specialists at the default point (seeds 0 and 1), one trained otherwise there (its
    move-entropy weight), a smoke amortized agent and the amortized agent fine-tuned there."""
    root = tmp_path_factory.mktemp("runs")
    for seed in (0, 1):
        smoke_runs.copy(f"specialist_{seed}", root / f"s{seed}")
    train(compose_config([*SMOKE, "train.ent_coef=0.1"]), root / "other")
    smoke_runs.copy("amortized", root / "amortized")
    smoke_runs.copy("finetuned", root / "finetuned")
    return root


def test_a_finished_run_is_kept_whole_and_evaluated_on_the_ledger_s_boards(runs, tmp_path, capsys):
    root = tmp_path / "ledger"
    main(["--root", str(root), "add", str(runs / "s0"), "--episodes", str(EPISODES)])
    (entry,) = ledger.entries(root)
    assert entry.name == "specialist_rho_ocular-0.01_rho_smear-0.3_fixation_ms-200.0_p_stag-0.8_seed-0_steps-4096"
    for kept in ledger.KEPT:
        assert (entry / kept).read_bytes() == (runs / "s0" / kept).read_bytes()
    assert not (entry / rundir.CHECKPOINT).exists() and not (entry / rundir.METRICS).exists()  # large, not kept
    e = ledger.read_entry(entry)
    assert e["kind"] == "specialist" and e["seed"] == 0 and e["env_steps"] == 4096
    assert e["point"] == {"rho_ocular": 0.01, "rho_smear": 0.3, "fixation_ms": 200.0, "p_stag": 0.8}
    settings = json.loads((entry / rundir.SETTINGS).read_text())
    assert settings == {"episodes": EPISODES, "policy": "sampled", "seed": ledger.SEED, "num_envs": ledger.NUM_ENVS}
    episodes = rundir.read_table(entry / rundir.EPISODES)
    assert len(episodes) == EPISODES and (episodes["run"] == str(entry)).all()
    capsys.readouterr()
    main(["--root", str(root), "list", "--csv"])
    from io import StringIO

    listed = pd.read_csv(StringIO(capsys.readouterr().out))
    assert listed[["name", "kind", "seed", "env_steps", "evaluated"]].values.tolist() == [
        [entry.name, "specialist", 0, 4096, EPISODES]
    ]


def test_an_entry_is_never_overwritten(runs, tmp_path):
    root = tmp_path / "ledger"
    (entry,) = ledger.add([runs / "s0"], root)
    before = {p.name: p.stat().st_mtime_ns for p in entry.iterdir()}
    assert ledger.add([runs / "s0"], root) == []  # the same network again: left as it is
    assert {p.name: p.stat().st_mtime_ns for p in entry.iterdir()} == before
    with pytest.raises(
        SystemExit, match=r"cannot be added: .* holds another agent, never overwritten; allowed another name"
    ):
        main(["--root", str(root), "add", str(runs / "s1"), "--name", entry.name])
    assert {p.name: p.stat().st_mtime_ns for p in entry.iterdir()} == before
    with pytest.raises(SystemExit, match=r"--name = 'x' is invalid: allowed with one run only \(given 2\)"):
        main(["--root", str(root), "add", str(runs / "s0"), str(runs / "s1"), "--name", "x"])
    assert ledger.entries(root) == [entry]


def test_an_unfinished_run_is_refused_before_anything_is_written(runs, tmp_path):
    unfinished = tmp_path / "unfinished"
    shutil.copytree(runs / "s1", unfinished)
    (unfinished / rundir.SUMMARY).unlink()
    root = tmp_path / "ledger"
    with pytest.raises(SystemExit, match=r"run '.*unfinished' is invalid: it lacks summary.json or model.pt"):
        main(["--root", str(root), "add", str(runs / "s0"), str(unfinished)])
    assert not root.exists()
    with pytest.raises(SystemExit, match=r"--episodes = 0 is invalid: allowed an integer >= 1"):
        main(["--root", str(root), "evaluate", "--episodes", "0"])


def test_the_distance_of_two_samples_of_one_player_is_about_their_features():
    """Two samples of one player: the squared distance's mean is the number of features (a
    chi-square's), whatever the features' scales; a constant feature is left out; a shifted mean
    is far."""
    rng = np.random.default_rng(0)
    scales = np.array([0.01, 1.0, 300.0, 5.0])
    draw = lambda n, shift=0.0: pd.DataFrame(  # noqa: E731
        np.c_[rng.normal(shift, 1.0, (n, 4)) * scales, np.ones(n)], columns=[*"abcd", "constant"]
    )
    d2 = [ledger.distance(draw(300), draw(200)) for _ in range(400)]
    assert {n for _, n in d2} == {4}
    assert np.mean([d for d, _ in d2]) == pytest.approx(4.0, rel=0.1)
    assert ledger.distance(draw(300), draw(300, shift=0.5))[0] > 100


def test_distances_pair_each_point_s_seeds_and_the_amortized_and_fine_tuned_agents_there(runs, tmp_path):
    root = tmp_path / "ledger"
    point = "rho_ocular-0.01_rho_smear-0.3_fixation_ms-200.0_p_stag-0.8"
    ledger.add([runs / "s0", runs / "s1", runs / "amortized"], root)
    ledger.add([runs / "other"], root, name="specialist_other")  # its default name is seed 0's
    (tuned,) = ledger.add([runs / "finetuned"], root)
    assert tuned.name == f"finetuned_{point}_seed-0_steps-4096" and ledger.read_entry(tuned)["kind"] == "finetuned"
    settings = ledger.evaluation_settings(EPISODES)
    ledger.evaluate(root, settings)
    amortized = next(e for e in ledger.entries(root) if e.name.startswith("amortized_"))
    assert (amortized / "points" / point / rundir.STEPS).is_file()  # the simulator's play at the specialists' point
    assert ledger.evaluate(root, settings) == []  # all evaluated: nothing played again
    table = ledger.distances(root)
    # seeds are entries that differ in their seed alone: the other specialist pairs with none
    s0, s1 = (f"specialist_{point}_seed-{seed}_steps-4096" for seed in (0, 1))
    assert table[table["kind"] == "seeds"][["a", "b"]].values.tolist() == [[s0, s1]]
    assert sorted(table[table["kind"] == "amortized"]["a"]) == sorted([s0, s1, "specialist_other"])
    assert sorted(table[table["kind"] == "finetuned"]["a"]) == sorted([s0, s1, "specialist_other"])
    assert (table["point"] == point).all() and (table["d2"] > 0).all() and len(table) == 7
