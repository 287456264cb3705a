"""Evaluating trained runs into their directories: the evaluate app's work (conf/evaluate.yaml).

Each trained run plays ``episodes`` evaluation episodes, written into its run directory as
``eval_steps.parquet`` (one row per step, cogmodel/evaluate/records.py), ``eval_episodes.parquet``
(one row per episode) and ``evaluation.json`` (the settings they were made with). Each row also
holds the run's id (its directory), seed, every ``cog`` parameter and A's mix (``cog.<key>``,
``env.partner_mix.<policy>``). A run already evaluated with the same settings is skipped; one
evaluated with other settings is refused unless ``replace``.

A run trained over a prior (conf/prior/) is evaluated at its config's point, the ``cog`` values
and mix its rows name, and refused where that point lies outside the prior it was trained over.
The app's own ``cog.<name>`` and ``p_stag`` keys move the evaluation to another point of that
prior (an amortized agent, ``experiment=amortized``, plays there as told): its tables then go to
``<run>/points/<name-value_...>/`` (``rho_ocular-0.05_fixation_ms-300.0``: a name any app's key
takes unquoted; ``points/index.json`` maps each name to its values), beside a ``config.yaml``
of the run moved to the point, so the analysis reads each point as a run of its own.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import load_agent, run_config
from cogmodel.config import parse_run
from cogmodel.device import resolve_device
from cogmodel.evaluate.records import evaluation_tables
from cogmodel.prior import PRIOR_PARAMS, config_at
from cogmodel.schema import ConfigError, bad, boolean
from cogmodel.settings import check_play

MODES = ("sampled", "greedy")  # how agent B's actions are drawn from its heads (the config key 'policy')


def settings_of(cfg: DictConfig) -> dict:
    """The app's checked settings; every error names the key, the value and what is allowed."""
    play = check_play(cfg)
    resolve_device(play.device, "device")  # one this machine lacks: refused before any work
    boolean(cfg, "", "replace")
    if cfg.policy not in MODES:
        raise ConfigError(f"config key 'policy' = {cfg.policy!r} is invalid: allowed one of {list(MODES)}")
    return {"episodes": play.episodes, "policy": cfg.policy, "seed": play.seed, "num_envs": play.num_envs}


def trained_runs(root: Path) -> list[Path]:
    """Every finished training run at or below ``root`` (the config key ``run``): a directory
    holding a model and its config."""
    if not root.is_dir():
        raise ConfigError(f"config key 'run' = '{root}' is invalid: allowed a directory holding training runs")
    runs = rundir.find_runs([root], holding=rundir.MODEL)
    if not runs:
        raise ConfigError(
            f"config key 'run' = '{root}' holds no trained run (a directory with {rundir.MODEL} "
            f"and {rundir.CONFIG}); train one with: python -m cogmodel.train"
        )
    return runs


def identity(cfg: DictConfig, run_dir: Path) -> dict:
    """The columns that name a run in every row: its directory, seed, cog parameters, A's mix."""
    return {
        "run": str(run_dir),
        "seed": cfg.seed,
        **{f"cog.{k}": v for k, v in cfg.cog.items()},
        **{f"env.partner_mix.{k}": v for k, v in cfg.env.partner_mix.items() if v is not None},  # A's policy set
    }


POINTS = "points"  # a run directory's subdirectory of evaluations at other points of its prior
INDEX = "index.json"  # points/index.json: each point directory's name -> the point's values


def point_name(point: dict[str, float]) -> str:
    """A point's directory name: ``<name>-<value>`` per parameter, joined by ``_``, in
    :data:`PRIOR_PARAMS` order (``rho_ocular-0.05_fixation_ms-300.0``). It holds no ``=``,
    ``,`` or space, so a path through it is passed to any app's key unquoted."""
    return "_".join(f"{n}-{point[n]!r}" for n in PRIOR_PARAMS if n in point)


def point_dir(run_dir: Path, point: dict[str, float] | None) -> Path:
    """Where ``run_dir``'s evaluation at ``point`` is written: the run itself at its own point
    (no point given), else ``<run>/points/<point_name(point)>``."""
    if not point:
        return run_dir
    return run_dir / POINTS / point_name(point)


def index_point(run_dir: Path, point: dict[str, float]) -> Path:
    """Add ``point`` to ``<run>/points/index.json`` (name -> values), under a lock on the
    directory, so evaluations at several points at once each add theirs; returns the index."""
    import fcntl

    points = run_dir / POINTS
    points.mkdir(parents=True, exist_ok=True)
    index = points / INDEX
    fd = os.open(points, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        held = json.loads(index.read_text()) if index.is_file() else {}
        held[point_name(point)] = {n: point[n] for n in PRIOR_PARAMS if n in point}
        rundir.write_json(dict(sorted(held.items())), index)
    finally:
        os.close(fd)  # releases the lock
    return index


def check_point(run_dir: Path, point: dict[str, float] | None = None) -> DictConfig:
    """The run's config at ``point`` (none: its own). Refused: a point other than its own for a
    run trained without a prior (it played one point only), and a point outside the prior a run
    was trained over (its agent never played there), a parameter that prior fixes moved included."""
    cfg, trained = run_config(run_dir)  # a foreign config.yaml is refused there, naming it
    point = point or {}
    if point and cfg.get("prior") is None:
        name = next(iter(point))
        raise bad(
            "p_stag" if name == "p_stag" else f"cog.{name}",
            point[name],
            f"null for {run_dir}, trained at one point (no prior); evaluating it elsewhere needs a run "
            "trained over a prior (python -m cogmodel.train experiment=amortized)",
        )
    cfg = config_at(cfg, point)
    run = parse_run(cfg)
    # the prior as trained, not as re-read at the point: a fixed entry is the run's own value
    outside = trained.prior.outside(run.env, run.cog) if trained.prior is not None else []
    if outside:
        where = "the point asked for" if point else "its config's point"
        raise ConfigError(
            f"{run_dir} was trained over a prior that does not hold {where} ({'; '.join(outside)}): "
            f"allowed points inside the run's prior"
        )
    return cfg


def evaluate_run(
    run_dir: Path, settings: dict, point: dict[str, float] | None = None, device: torch.device | str = "cpu"
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(steps, episodes) of the trained agent in ``run_dir`` at ``settings``, at ``point`` of its
    prior (none: the run's own point), played on ``device``; the rows name the directory
    :func:`point_dir` gives."""
    agent = load_agent(run_dir, device)[0]
    cfg = check_point(run_dir, point)
    steps, episodes = evaluation_tables(
        agent,
        parse_run(cfg),
        settings["episodes"],
        settings["seed"],
        settings["num_envs"],
        greedy=settings["policy"] == "greedy",
    )
    ident = pd.DataFrame([identity(cfg, point_dir(run_dir, point))])
    return tuple(ident.merge(t, how="cross") for t in (steps, episodes))


def to_evaluate(
    runs: list[Path], settings: dict, replace: bool = False, point: dict[str, float] | None = None, root=None
) -> list[Path]:
    """The runs of ``runs`` that need an evaluation at ``settings`` (at ``point``, see
    :func:`point_dir`), each checked without writing anything: its config at the point
    (:func:`check_point`), its network loaded, and an evaluation made before with other
    settings refused unless ``replace``. A run evaluated with the same settings is left out.
    The refusals name the config key ``run`` = ``root`` (default: the run's own directory)."""
    todo = []
    for run_dir in runs:
        value = str(run_dir if root is None else root)
        try:
            load_agent(run_dir)  # its config and network read back: a truncated model.pt is refused here
        except ConfigError as error:
            raise rundir.refused("run", value, str(error)) from None
        check_point(run_dir, point)
        done = point_dir(run_dir, point) / rundir.SETTINGS
        if done.is_file():
            try:
                before = json.loads(done.read_text())
            except ValueError as error:
                before = {"unreadable": rundir.one_line(error)}
            if before == settings:
                continue
            if not replace:
                diff = [k for k in sorted(set(before) | set(settings)) if before.get(k) != settings.get(k)]
                what = "; ".join(f"{k} = {before.get(k)!r}, now {settings.get(k)!r}" for k in diff)
                raise rundir.refused(
                    "replace",
                    False,
                    f"{done} holds an evaluation made with other settings ({what}): set replace=true to "
                    f"replace its {rundir.STEPS} and {rundir.EPISODES}",
                )
        todo.append(run_dir)
    return todo


def evaluate_runs(
    runs: list[Path],
    settings: dict,
    replace: bool = False,
    point: dict[str, float] | None = None,
    device: torch.device | str = "cpu",
) -> list[Path]:
    """Evaluate each of ``runs`` not yet evaluated at ``settings`` (at ``point``, see
    :func:`point_dir`); returns the directories written. Every run is checked before any is
    evaluated (:func:`to_evaluate`, which the evaluate app's check also runs before Hydra
    writes anything)."""
    written = []
    for run_dir in to_evaluate(runs, settings, replace, point):
        steps, episodes = evaluate_run(run_dir, settings, point, device)
        out = point_dir(run_dir, point)
        if out != run_dir:
            out.mkdir(parents=True, exist_ok=True)
            OmegaConf.save(check_point(run_dir, point), out / rundir.CONFIG)
            index_point(run_dir, point)
        rundir.write_table(steps, out / rundir.STEPS)
        rundir.write_table(episodes, out / rundir.EPISODES)
        rundir.write_json(settings, out / rundir.SETTINGS)  # last: it marks the evaluation complete
        print(f"evaluated {out}: mean return {episodes['return'].mean():.3f} over {len(episodes)} episodes")
        written.append(out)
    return written
