"""``python -m bench.env``: steps/s of the batched engine against Gymnasium's SyncVectorEnv.

Measures, in one process and with the same random actions, the engine's batched step at
several batch sizes and ``gymnasium.vector.SyncVectorEnv`` over single ``cogmodel/StagHunt-v0``
envs, on one torch thread, and the engine at 256 games on two; ``engine_256_prior`` is the
engine at 256 games drawing every game's parameters from ``conf/prior/default.yaml`` (per-game
blur matrices and batched products where the shared engine has one blur). Each figure is the
median over repeats (env steps per second: batched steps times games), and the JSON holds every repeat.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cogmodel  # noqa: F401  (registers the env; first, so OpenMP's wait policy is set before torch loads)
import gymnasium as gym
import numpy as np
import torch
from bench.report import write
from cogmodel.config import load_config, load_prior, parse
from cogmodel.env.engine import StagHunt


def engine_sps(num_envs: int, steps: int, seed: int, prior: str | None = None) -> float:
    env, cog = parse(load_config())
    game = StagHunt(env, cog, num_envs, prior=None if prior is None else load_prior(prior, env, cog))
    game.reset(seed)
    gen = torch.Generator().manual_seed(seed)
    moves = torch.randint(0, 5, (steps, num_envs), generator=gen)
    gazes = torch.randint(0, game.env.n_cells, (steps, num_envs), generator=gen)
    for i in range(min(steps, 10)):  # warm-up
        game.step(moves[i], gazes[i])
    start = time.perf_counter()
    for i in range(steps):
        game.step(moves[i], gazes[i])
    return steps * num_envs / (time.perf_counter() - start)


def sync_sps(num_envs: int, steps: int, seed: int) -> float:
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("cogmodel/StagHunt-v0") for _ in range(num_envs)],
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = np.stack([rng.integers(0, 5, (steps, num_envs)), rng.integers(0, 25, (steps, num_envs))], -1)
    for i in range(min(steps, 3)):
        envs.step(actions[i])
    start = time.perf_counter()
    for i in range(steps):
        envs.step(actions[i])
    return steps * num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/env.json"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sync-envs", type=int, default=64)
    args = parser.parse_args()
    runs: dict[str, list[float]] = {}
    for _ in range(args.repeats):  # interleaved, so drift in machine load hits every figure alike
        torch.set_num_threads(1)  # the apps' default
        for n, steps in ((1, 400), (64, 200), (256, 100)):
            runs.setdefault(f"engine_{n}", []).append(engine_sps(n, steps, seed=0))
        runs.setdefault("engine_256_prior", []).append(engine_sps(256, 100, seed=0, prior="default"))
        runs.setdefault(f"sync_vector_{args.sync_envs}", []).append(sync_sps(args.sync_envs, 30, seed=0))
        torch.set_num_threads(2)  # both cores of the target machine
        runs.setdefault("engine_256_2threads", []).append(engine_sps(256, 100, seed=0))
    median = {k: statistics.median(v) for k, v in runs.items()}
    ratio = median["engine_256"] / median[f"sync_vector_{args.sync_envs}"]
    write(args.out, median, runs, "ratio_engine_256_vs_sync", ratio, torch_threads="1 unless the name says 2threads")


if __name__ == "__main__":
    main()
