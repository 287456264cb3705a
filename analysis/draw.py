"""Every figure for a set of runs: evaluate what needs it, then draw (the analysis app's work).

Runs not yet evaluated are evaluated first (conf/evaluate.yaml's settings; ``episodes``
overrides the count); runs evaluated before keep their evaluation, whatever its settings.
Figures go to ``out`` as PNG and PDF, and the tables behind them as CSV, so a reader can check
any number drawn. The film strip replays episodes of one trained run (:mod:`analysis.film`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import OmegaConf

from analysis import NO_RUNS, atlas, figures
from analysis.film import choose_films, film_gif, film_strip, person_films, replay, replay_person
from analysis.load import load, run_table
from cogmodel import rundir
from cogmodel.evaluate.people import find_sessions, finished
from cogmodel.evaluate.runs import evaluate_runs, settings_of
from cogmodel.rundir import find_runs
from cogmodel.schema import CONF_DIR


def film_run_of(trained: list[Path], film_run: Path | None, roots: list[str]) -> Path:
    """The trained run to film: ``film_run`` if it is one of ``trained``, else the first."""
    if film_run is None:
        return trained[0]
    found = [r for r in trained if r.resolve() == film_run.resolve()]
    if not found:
        raise SystemExit(
            f"--film-run = '{film_run}' is invalid: allowed one of the trained runs (directories with "
            f"{rundir.MODEL}) under {', '.join(roots)}: {[str(r) for r in trained]}"
        )
    return found[0]


GROUP = "group"  # the figures' row: agents, or people
AGENTS, PEOPLE = "agents", "people"


def people_steps(steps: pd.DataFrame, sessions: list[Path]) -> pd.DataFrame:
    """The finished episodes' steps of person ``sessions`` among ``steps``, with ``run`` the
    participant: a person, not a session, is the unit of replication, as a trained agent is."""
    mine = steps[steps.run.isin([str(s) for s in sessions])]
    mine, _ = finished(mine)
    return mine.assign(session_dir=mine.run, run=mine.participant.astype(str))


def draw_atlas(table: pd.DataFrame, steps: pd.DataFrame, episodes: pd.DataFrame, out: Path) -> list[Path]:
    """The atlas of runs trained with both gaze modes (analysis/atlas.py): ``atlas.csv`` and its
    heat-maps over the first two swept keys, one pair of figures per value of any further ones.
    Runs that differ in gaze mode and seed alone are one cell: its row, and no heat-map."""
    axes = [c for c in figures.swept(table) if c != atlas.GAZE]
    one_cell = not axes
    if one_cell:
        axes = [c for c in table.columns if c.startswith("cog.")][:1]  # a key the one cell holds fixed
    grid = atlas.cells(table, atlas.per_run(steps, episodes), axes)
    grid.to_csv(out / "atlas.csv", index=False)
    if one_cell:
        return []
    written: list[Path] = []
    point = atlas.default_point(table, axes[:2]) if len(axes) <= 2 else None
    for values, part in grid.groupby(axes[2:]) if len(axes) > 2 else [((), grid)]:
        suffix = "".join(f"_{k.split('.')[-1]}-{v}" for k, v in zip(axes[2:], np.atleast_1d(values)))
        for name, measures in (("atlas", atlas.MEASURES[: -len(atlas.SHARES)]), ("atlas_gaze", atlas.SHARES)):
            written += figures.save(atlas.heatmaps(part, axes[:2], measures, point), out, f"{name}{suffix}")
    return written


def draw_all(
    roots: list[str],
    out: Path,
    episodes: int | None = None,
    film_policies: Sequence[str] | None = None,
    film_episodes: Sequence[int] = (),
    film_run: Path | None = None,
) -> list[Path]:
    """Evaluate what needs it, then draw every figure for the runs under ``roots`` into ``out``,
    and for the person sessions under them (directories holding ``session.json`` beside
    ``eval_steps.parquet``, cogmodel/evaluate/people.py) Figure 2 against the ideal observer's
    entropy, the gaze heat-map and the film strip beside the agents'. The film strip's run,
    ``film_run``, and boards, ``film_policies`` and ``film_episodes``, are checked first
    (:func:`analysis.film.choose_films`); a bad one stops with SystemExit."""
    runs, sessions = find_runs(roots), find_sessions(roots)
    if not runs and not sessions:
        raise SystemExit(NO_RUNS.format(roots=", ".join(roots)))
    cfg = OmegaConf.load(CONF_DIR / "evaluate.yaml")
    cfg.run = roots[0]
    if episodes is not None:
        cfg.episodes = episodes
    settings = settings_of(cfg)
    trained = [r for r in runs if (r / rundir.MODEL).is_file()]
    films = []
    if not trained and (film_policies is not None or film_episodes or film_run is not None):
        raise SystemExit(
            f"--film-policy, --film-episode and --film-run choose what to film, but no run under "
            f"{', '.join(roots)} holds a trained model ({rundir.MODEL}) to film"
        )
    if trained:
        film_dir = film_run_of(trained, film_run, roots)
        try:
            films = choose_films(film_dir, settings["seed"], film_policies, list(film_episodes))
        except ValueError as e:
            raise SystemExit(str(e)) from None  # the message says all: no traceback for a mistyped option
    torch.set_num_threads(cfg.threads)
    evaluate_runs([r for r in trained if not (r / rundir.SETTINGS).is_file()], settings)
    table = run_table(runs)
    metrics, all_steps, all_episodes = load(roots, "metrics"), load(roots, "steps"), load(roots, "episodes")
    person = [str(s) for s in sessions]
    steps = all_steps[~all_steps.run.isin(person)] if len(all_steps) else all_steps
    episodes_ = all_episodes[~all_episodes.run.isin(person)] if len(all_episodes) else all_episodes
    people = people_steps(all_steps, sessions) if sessions else pd.DataFrame()
    # Where a pinned gaze looks says nothing of where B chooses to: the gaze figures read the
    # runs whose gaze head chooses (all of them unless some ran at agent.gaze=centre).
    pinned = table.loc[table[atlas.GAZE].astype(str) == "centre", "run"] if atlas.GAZE in table else []
    gazing = steps[~steps.run.isin(pinned)] if len(steps) else steps
    written: list[Path] = []
    out.mkdir(parents=True, exist_ok=True)
    if len(table):
        table.to_csv(out / "runs.csv", index=False)
    if len(metrics):
        written += figures.save(figures.learning_curves(metrics, table), out, "learning_curves")
    if len(gazing):
        if figures.has_reading(gazing, "intent_entropy"):  # an agent's intent head
            written += figures.save(figures.figure2_entropy(gazing), out, "figure2_entropy")
        written += figures.save(figures.figure2_mix(gazing), out, "figure2_mix")
    if len(steps):
        params = figures.swept(table) or [None]
        for p in params:
            name = "outcomes" if p is None else f"outcomes_by_{p.replace('.', '_')}"
            written += figures.save(figures.outcomes_by_parameter(episodes_, p), out, name)
        summary = episodes_.groupby("run")[["return", "length", "saccades"]].mean()
        summary.to_csv(out / "episodes_by_run.csv")
        if atlas.is_atlas(table):
            written += draw_atlas(table, steps, episodes_, out)
    both = pd.concat([gazing.assign(**{GROUP: AGENTS}), people.assign(**{GROUP: PEOPLE})], ignore_index=True)
    rows = GROUP if len(people) and len(gazing) else None
    if len(both) and figures.has_reading(both, "ideal_entropy"):
        written += figures.save(figures.figure2_ideal(both, rows=rows), out, "figure2_ideal")
    if len(both):
        first = run_table(runs[:1] or sessions[:1]).iloc[0]
        w_deg = first["env.deg_per_image"] * min(1.0, first["env.width"] / first["env.height"])
        h_deg = first["env.deg_per_image"] * min(1.0, first["env.height"] / first["env.width"])
        written += figures.save(
            figures.gaze_heatmap(both, w_deg, h_deg, (first["env.height"], first["env.width"]), rows),
            out,
            "gaze_heatmap",
        )
    if sessions:
        mine, _ = finished(all_episodes[all_episodes.run.isin(person)])
        by = mine.groupby(["participant", "session"])[["return", "length", "saccades"]].mean()
        by.assign(episodes=mine.groupby(["participant", "session"]).size()).to_csv(out / "episodes_by_participant.csv")
    film_rows, frames, titles = [], [], []
    for f in films:
        frames.append(replay(film_dir, seed=settings["seed"] + f.board, greedy=settings["policy"] == "greedy"))
        titles.append(f"Board {f.board} ({f.choice}): A follows the {frames[-1][0]['partner']} policy")
        film_rows.append(
            {"run": str(film_dir), "choice": f.choice, "board": f.board, "board_seed": settings["seed"] + f.board}
        )
    if sessions:  # the first session's games, one per policy of A
        session = sessions[0]
        mine = all_steps[all_steps.run == str(session)]
        seed = int(OmegaConf.load(session / rundir.CONFIG).play.seed)
        participant = str(mine.participant.iloc[0])
        for f in person_films(session, mine):
            frames.append(replay_person(session, mine, f.board))
            titles.append(f"{participant}, game {f.board}: A follows the {frames[-1][0]['partner']} policy")
            film_rows.append(
                {
                    "run": participant,
                    "session": str(session),
                    "choice": f.choice,
                    "board": f.board,
                    "board_seed": seed + f.board,
                }
            )
    if frames:
        pd.DataFrame(
            [
                {
                    **row,
                    "partner_policy": e[0]["partner"],
                    "outcome": e[-1]["outcome"],
                    "length": len(e) - 1,
                    "return": sum(x["reward"] for x in e[:-1]),
                }
                for row, e in zip(film_rows, frames)
            ]
        ).to_csv(out / "film.csv", index=False)
        written += figures.save(film_strip(frames, titles=titles), out, "film_strip")
        written.append(film_gif(frames, out / "film.gif", titles=titles))
    return written
