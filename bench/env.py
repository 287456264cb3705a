"""``python -m bench.env``: steps/s of the batched engine against Gymnasium's SyncVectorEnv.

Measures, in one process and with the same random actions, the engine's batched step at
several batch sizes and ``gymnasium.vector.SyncVectorEnv`` over single ``cogmodel/StagHunt-v0``
envs, on one torch thread, and the engine at 256 games on two; ``engine_256_prior`` is the
engine at 256 games drawing every game's parameters from ``conf/prior/default.yaml`` (per-game
blur matrices and batched products where the shared engine has one blur). Each figure is the
median over repeats (env steps per second: batched steps times games), and the JSON holds every repeat.

``engine_floor`` in the JSON: at 256 games on one thread, the share of a
step's time of each of its phases (:func:`step_phases`: timers around the engine's methods and
the glimpse's two stages, ``GlimpseSensor.colour_index`` and ``cut``), the minor page faults per step, and the floor of the 786,432
values a step writes (:func:`floor_ms`: a fill, a copy, a gather, the cut from a given index),
with the step's time over each (docs/decisions.md, "The eyes and the glimpse").
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import time
from collections import defaultdict
from contextlib import ExitStack
from pathlib import Path
from unittest import mock

import cogmodel  # noqa: F401  (registers the env; first, so OpenMP's wait policy is set before torch loads)

# isort: split
import gymnasium as gym
import numpy as np
import torch

from bench.report import timed, write
from cogmodel.config import load_config, parse
from cogmodel.env import engine
from cogmodel.env.engine import StagHunt
from cogmodel.env.partner import PartnerMix
from cogmodel.prior import load_prior
from cogmodel.vision.gaze import Gaze


def warm_game(num_envs: int, steps: int, seed: int, prior: str | None = None):
    """(engine, moves, gazes): ``num_envs`` games at the default config, reset and stepped 10
    times (warm-up), and ``steps`` random actions of each, all from ``seed``."""
    env, cog = parse(load_config())
    game = StagHunt(env, cog, num_envs, prior=None if prior is None else load_prior(prior, env, cog))
    game.reset(seed)
    gen = torch.Generator().manual_seed(seed)
    moves = torch.randint(0, 5, (steps, num_envs), generator=gen)
    gazes = torch.randint(0, game.env.n_cells, (steps, num_envs), generator=gen)
    for i in range(min(steps, 10)):
        game.step(moves[i], gazes[i])
    return game, moves, gazes


def engine_sps(num_envs: int, steps: int, seed: int, prior: str | None = None) -> float:
    game, moves, gazes = warm_game(num_envs, steps, seed, prior)
    start = time.perf_counter()
    for i in range(steps):
        game.step(moves[i], gazes[i])
    return steps * num_envs / (time.perf_counter() - start)


def sync_sps(num_envs: int, steps: int, seed: int) -> float:
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make("cogmodel/StagHunt-v0") for _ in range(num_envs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = np.stack([rng.integers(0, 5, (steps, num_envs)), rng.integers(0, 25, (steps, num_envs))], -1)
    for i in range(min(steps, 3)):
        envs.step(actions[i])
    start = time.perf_counter()
    for i in range(steps):
        envs.step(actions[i])
    return steps * num_envs / (time.perf_counter() - start)


# ---- where a step's time goes, and the floor --------------------------------------------------

STEP_PHASES = (  # (owner, attribute, phase); none of these calls another of them
    (engine.streams, "normal", "gaze: landing noise and saccade"),
    (Gaze, "saccade", "gaze: landing noise and saccade"),
    (PartnerMix, "moves", "A's move (policies)"),
    (StagHunt, "_respawn", "plant respawn"),
    (StagHunt, "_start", "new boards of finished games"),
    (StagHunt, "_set_hunt_eta", "new boards of finished games"),
    (StagHunt, "_update_fields", "distance fields"),
    (StagHunt, "cell_types", "cell types"),
)
GLIMPSE = (("colour_index", "glimpse: colour index"), ("cut", "glimpse: cut (gather, blurs, layout)"))
REST = "B's move, rules, rewards, info, checks"


def step_phases(num_envs: int, steps: int, seed: int) -> dict:
    """``ms``: mean ms per ``StagHunt.step`` of each phase (:data:`STEP_PHASES`, the glimpse's
    stages :data:`GLIMPSE` and the rest of ``step``, :data:`REST`), at the default config with
    random actions, as :func:`engine_sps` plays; "step" is the whole (the observations of
    finished games, ``final_obs``, count in the glimpse's stages too). ``minor_faults``: the
    process's minor page faults per step meanwhile."""
    game, moves, gazes = warm_game(num_envs, steps, seed)
    spent: dict[str, float] = defaultdict(float)
    sensor = game.sensor
    with ExitStack() as stack:
        for owner, name, phase in STEP_PHASES:
            stack.enter_context(mock.patch.object(owner, name, timed(spent, phase, getattr(owner, name))))
        for name, phase in GLIMPSE:  # the sensor's own two stages, timed where they run
            stack.enter_context(mock.patch.object(sensor, name, timed(spent, phase, getattr(sensor, name))))
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        start = time.perf_counter()
        for i in range(steps):
            game.step(moves[i], gazes[i])
        total = time.perf_counter() - start
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    ms = {
        phase: 1e3 * spent[phase] / steps
        for phase in dict.fromkeys([*(p for _, _, p in STEP_PHASES), *(p for _, p in GLIMPSE)])
    }
    ms[REST] = 1e3 * total / steps - sum(ms.values())
    ms["step"] = 1e3 * total / steps
    return {"ms": ms, "minor_faults": faults / steps}


def floor_ms(num_envs: int, seed: int, calls: int = 50) -> dict[str, float]:
    """Mean ms per call of the cheapest ways to produce the (num_envs, S * 3, p, p) float32
    observation a step writes (786,432 values at 256 games), at the default config, each into a
    new tensor as a step must: ``full`` one value everywhere, ``clone`` a copy of an
    observation, ``gather`` its colour values looked up in the sprite table by an index
    computed beforehand, ``cut`` that gather, both blur products and the layout copy (the
    glimpse without its index arithmetic), ``glimpse`` the whole ``GlimpseSensor.from_cells``
    from cell types computed beforehand."""
    env, cog = parse(load_config())
    game = StagHunt(env, cog, num_envs, final_obs=False)
    obs = game.reset(seed)["glimpse"]
    sensor = game.sensor
    types, gaze_xy = game.cell_types(), game.gaze_xy
    index = sensor.colour_index(types, gaze_xy).clone()
    ways = {
        "full": lambda: torch.full(obs.shape, 0.5),
        "clone": obs.clone,
        "gather": lambda: sensor.planes.index_select(1, index),
        "cut": lambda: sensor.cut(index, num_envs),
        "glimpse": lambda: sensor.from_cells(types, gaze_xy),
    }
    result = {}
    for name, fn in ways.items():
        for _ in range(3):
            fn()
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        result[name] = 1e3 * (time.perf_counter() - start) / calls
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/env.json"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sync-envs", type=int, default=64)
    args = parser.parse_args()
    runs: dict[str, list[float]] = {}
    phases: dict[str, list[float]] = defaultdict(list)
    floors: dict[str, list[float]] = defaultdict(list)
    faults: list[float] = []
    for _ in range(args.repeats):  # interleaved, so drift in machine load hits every figure alike
        torch.set_num_threads(1)  # the apps' default
        for n, steps in ((1, 400), (64, 200), (256, 100)):
            runs.setdefault(f"engine_{n}", []).append(engine_sps(n, steps, seed=0))
        profile = step_phases(256, 100, seed=0)
        faults.append(profile["minor_faults"])
        for phase, ms in profile["ms"].items():
            phases[phase].append(ms)
        for way, ms in floor_ms(256, seed=0).items():
            floors[way].append(ms)
        runs.setdefault("engine_256_prior", []).append(engine_sps(256, 100, seed=0, prior="default"))
        runs.setdefault(f"sync_vector_{args.sync_envs}", []).append(sync_sps(args.sync_envs, 30, seed=0))
        torch.set_num_threads(2)  # both cores of the target machine
        runs.setdefault("engine_256_2threads", []).append(engine_sps(256, 100, seed=0))
    median = {k: statistics.median(v) for k, v in runs.items()}
    ratio = median["engine_256"] / median[f"sync_vector_{args.sync_envs}"]
    # Where a step's time goes at 256 games, and how close it comes to the floor of the values it writes.
    step_ms = 256e3 / median["engine_256"]
    phase_ms = {phase: statistics.median(v) for phase, v in phases.items()}
    floor = {way: statistics.median(v) for way, v in floors.items()}
    cog = parse(load_config())[1]
    engine_floor = {
        "values_per_step": 256 * cog.n_scales * 3 * cog.patch_px**2,
        "step_ms": step_ms,
        "phase_ms": phase_ms,
        "phase_share": {phase: ms / phase_ms["step"] for phase, ms in phase_ms.items()},
        "minor_faults_per_step": statistics.median(faults),
        "floor_ms": floor,
        "step_over_floor": {way: step_ms / ms for way, ms in floor.items()},
        "repeats": {"phase_ms": phases, "floor_ms": floors, "minor_faults_per_step": faults},
    }
    write(
        args.out,
        median,
        runs,
        "ratio_engine_256_vs_sync",
        ratio,
        torch_threads="1 unless the name says 2threads",
        engine_floor=engine_floor,
    )
    print(
        json.dumps(
            {
                "step_ms": round(step_ms, 3),
                "floor_ms": {k: round(v, 3) for k, v in floor.items()},
                "phase_share": {k: round(v, 3) for k, v in engine_floor["phase_share"].items()},
            }
        )
    )


if __name__ == "__main__":
    main()
