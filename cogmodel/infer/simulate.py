"""The simulations: the amortized agent's play at parameters drawn from the prior, as one row per
episode of its parameters and its features (cogmodel/infer/features.py).

Every episode plays at its own draw: the engine draws the space's parameters from the inference's
uniform prior at each reset (the agent's own edges are a training device, not a prior to infer
under), and the agent is told them as in training. Episodes are written in files of
``infer.chunk``; file ``c`` plays games seeded ``infer.seed + c * num_envs + i``, so a killed
simulate goes on at its first missing file and writes what it would have written.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.agent.model import Agent
from cogmodel.agent.player import AgentPlayer
from cogmodel.config import RunConfig, parse_run
from cogmodel.device import resolve_device
from cogmodel.env.engine import StagHunt
from cogmodel.episodes import play
from cogmodel.evaluate.records import StepRecorder
from cogmodel.infer.features import episode_features
from cogmodel.infer.spec import InferSpec
from cogmodel.prior import PRIOR_PARAMS
from cogmodel.schema import ConfigError

SIMULATIONS, SETTINGS = "simulations", "settings.json"
# What the simulations depend on: a simulate resumed at other values of these is refused.
SHAPING = ("agent", "space", "chunk", "seed")


def theta_columns(spec: InferSpec) -> list[str]:
    return [f"theta_{n}" for n in spec.names]


def chunk_episodes(spec: InferSpec, c: int) -> int:
    return min(spec.chunk, spec.simulations - c * spec.chunk)


def play_prior(agent: Agent, run: RunConfig, spec: InferSpec, episodes: int, seed: int) -> pd.DataFrame:
    """``episodes`` episodes of ``agent`` in games seeded ``seed + i``, each at its own draw from the
    inference's prior: one row per episode, its parameters (``theta_<name>``) and features."""
    game = StagHunt(
        run.env,
        run.cog,
        min(run.train.num_envs, episodes),
        final_obs=False,
        observe=agent.observes,
        prior=spec.prior(run),
        device=agent.move.weight.device,  # the games play where the network is
    )
    generator = torch.Generator(game.device).manual_seed(seed)
    policy = AgentPlayer(agent, greedy=False, generator=generator)
    recorder = StepRecorder(game, policy)
    columns = [PRIOR_PARAMS.index(n) for n in spec.names]
    thetas: list[np.ndarray] = []

    def on_step(move, gaze, reward, done, info) -> None:
        recorder(move, gaze, reward, done, info)
        thetas.append(info["params"][:, columns].cpu().numpy().copy())  # each row's game's draw

    play(game, policy, episodes, seed, on_step=on_step)
    steps = recorder.frame()
    steps[theta_columns(spec)] = np.concatenate(thetas)
    features = episode_features(steps, run.env, game.partner_names, "infer.agent")
    per_episode = steps.groupby(["game", "episode"], sort=True)[theta_columns(spec)].first().reset_index()
    return per_episode.merge(features, on=["game", "episode"])


def check_simulations(spec: InferSpec, out: Path, step: str = "simulate") -> None:
    """Refuse to add to (or, ``step`` train, to read) simulations made at other settings
    (:data:`SHAPING`), naming the keys."""
    saved = out / SETTINGS
    if not saved.is_file():
        return
    differ = rundir.differences(json.loads(saved.read_text()), shaping(spec))
    if differ:
        keys = ", ".join(f"infer.{k} = {now!r} (the simulations' {was!r})" for k, was, now in differ)
        raise ConfigError(
            f"config key 'step' = {step!r} cannot go on: {out} holds simulations made at other settings: "
            f"{keys}; allowed the same settings (or another infer.name, whose directory is its own)"
        )


def shaping(spec: InferSpec) -> dict:
    return {
        "agent": str(spec.agent),
        "space": {k: [d.low, d.high] for k, d in spec.space.items()},
        "chunk": spec.chunk,
        "seed": spec.seed,
    }


def simulate(spec: InferSpec, root: Path, progress: bool = True) -> Path:
    """Write ``infer.simulations`` episodes into ``<root>/simulations/<c>.parquet``, skipping the
    files already there; returns the directory."""
    out = root / SIMULATIONS
    check_simulations(spec, out)
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_json(shaping(spec), out / SETTINGS)
    agent, cfg = load_agent(spec.agent, resolve_device(spec.device, "infer.device"))
    run = parse_run(cfg)
    torch.set_num_threads(run.train.threads)
    chunks = -(-spec.simulations // spec.chunk)
    todo = [c for c in range(chunks) if not (out / f"{c:05d}.parquet").is_file()]
    bar = tqdm(total=spec.simulations, unit="sim", disable=not progress, desc="simulate")
    bar.update(spec.simulations - sum(chunk_episodes(spec, c) for c in todo))
    start = time.perf_counter()
    for c in todo:
        table = play_prior(agent, run, spec, chunk_episodes(spec, c), spec.seed + c * run.train.num_envs)
        rundir.write_table(table, out / f"{c:05d}.parquet")
        bar.update(len(table))
    bar.close()
    if todo:
        done = sum(chunk_episodes(spec, c) for c in todo)
        print(f"simulated {done} episodes in {time.perf_counter() - start:.0f} s into {out}", flush=True)
    return out


def check_simulated(spec: InferSpec, root: Path) -> None:
    """The inference's simulations are all there, made at its settings, each file readable with
    the parameters' and the features' columns; refused where simulate has not finished."""
    from cogmodel.infer.check import readable_table
    from cogmodel.infer.estimator import columns

    out = root / SIMULATIONS
    check_simulations(spec, out, "train")
    chunks = -(-spec.simulations // spec.chunk)
    missing = [c for c in range(chunks) if not (out / f"{c:05d}.parquet").is_file()]
    if missing:
        raise ConfigError(
            f"config key 'step' = 'train' is invalid: {out} lacks {len(missing)} of its {chunks} simulation "
            f"files; run step=simulate first (it goes on where it stopped)"
        )
    needed = [*theta_columns(spec), *columns(spec)]
    for c in range(chunks):
        again = "remove it and run step=simulate again (it writes the missing files)"
        readable_table(out / f"{c:05d}.parquet", "step", "train", needed, again)


def read_simulations(spec: InferSpec, root: Path) -> pd.DataFrame:
    """Every simulation file of the inference, in order (:func:`check_simulated` first)."""
    check_simulated(spec, root)
    out = root / SIMULATIONS
    chunks = -(-spec.simulations // spec.chunk)
    return pd.concat([rundir.read_table(out / f"{c:05d}.parquet") for c in range(chunks)], ignore_index=True)
