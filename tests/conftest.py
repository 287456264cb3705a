"""Shared fixtures and helpers for the cogmodel test suite."""

from __future__ import annotations

import copy
import fcntl
import os
import shutil
from collections import deque
from collections.abc import Sequence
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

import cogmodel  # noqa: F401  (first, so OpenMP's wait policy is set before torch loads)

# isort: split
import torch

from cogmodel.config import load_config, parse
from cogmodel.env.engine import StagHunt
from cogmodel.env.paths import DOWN, LEFT, RIGHT, STAND, UP
from cogmodel.schema import CONF_DIR

torch.set_num_threads(1)

INF = float("inf")
# (row, col) displacement of each move, written out here independently of the package.
DELTA = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1), STAND: (0, 0)}


def compose_config(
    overrides: Sequence[str] = (), config_name: str = "train", return_hydra_config: bool = False
) -> DictConfig:
    """The config an app composes: conf/``config_name``.yaml with Hydra ``overrides``, through
    Hydra's compose API (the one way every test builds an app's config). With the default
    ``config_name`` it is a :data:`cogmodel.fit.space.Compose`."""
    if return_hydra_config:  # hydra.runtime holds the working directory at composition: never reused
        return _compose(overrides, config_name, True)
    key = (tuple(overrides), config_name)
    if key not in _COMPOSED:
        _COMPOSED[key] = _compose(overrides, config_name, False)
    return copy.deepcopy(_COMPOSED[key])  # a test may change its config: each gets its own


# Each composition once per test process: conf/ does not change while tests run, and Hydra's
# composition (about 0.3 s) is most of many tests' time, since checks compose a fit's trial grid.
_COMPOSED: dict[tuple, DictConfig] = {}


def _compose(overrides: Sequence[str], config_name: str, return_hydra_config: bool) -> DictConfig:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides), return_hydra_config=return_hydra_config)


# experiment=amortized's told block switched off: a conditioned agent told its values through
# the encoder alone, its advantages and gaze entropy as a specialist's.
UNTOLD = "agent.told=false"


# A smoke training's config: its evaluation of 16 episodes, no TensorBoard.
SMOKE = ("+experiment@_global_=smoke", "train.eval_episodes=16", "train.tensorboard=false")
# The smoke trainings the suite shares (specialists at the default point, the amortized agent, the
# amortized agent fine-tuned at the default point), by name: each name's overrides of conf/train.yaml.
SMOKE_RUNS = {
    "specialist_0": (*SMOKE, "seed=0"),
    "specialist_1": (*SMOKE, "seed=1"),
    "amortized": ("experiment=amortized", *SMOKE),
    "finetuned": ("experiment=finetune", *SMOKE),
}


class SmokeRuns:
    """The trainings of :data:`SMOKE_RUNS`, each trained once per test session (by whichever worker
    first needs it) under ``root``, and given to each test module as a copy of its own (tests write into runs: evaluations,
    points, ledger entries), so that no module sees another's files."""

    def __init__(self, root: Path):
        self.root = root

    def _trained(self, name: str) -> Path:
        run = self.root / name
        # One training for every worker of the suite: the first to need a run trains it under
        # its lock, beside it, and moves it into place whole; the others wait and read it.
        with open(self.root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (run / "summary.json").is_file():
                from cogmodel.train.loop import train

                init = (f"train.init={self._trained('amortized')}",) if name == "finetuned" else ()
                partial = self.root / f"{name}.partial"
                shutil.rmtree(partial, ignore_errors=True)
                train(compose_config([*SMOKE_RUNS[name], *init]), partial)
                partial.rename(run)
        return run

    def copy(self, name: str, dest: Path) -> Path:
        """A copy of the smoke run ``name`` at ``dest`` (a new directory)."""
        shutil.copytree(self._trained(name), dest)
        return dest


@pytest.fixture(scope="session")
def smoke_runs(tmp_path_factory) -> SmokeRuns:
    # pytest-xdist's workers share the base temporary directory's parent
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "smoke_runs"
    root.mkdir(exist_ok=True)
    return SmokeRuns(root)


def compose_smoke(*overrides: str) -> DictConfig:
    """conf/train.yaml at ``experiment=smoke`` (a training of seconds) with ``overrides``."""
    return compose_config(["experiment=smoke", *overrides])


def make_game(
    num_envs: int = 1,
    env: dict | None = None,
    cog: dict | None = None,
    autoreset: bool = True,
    observe: Sequence[str] = (),
) -> StagHunt:
    """An engine at the default config with ``env`` / ``cog`` overrides, making the observation
    entries ``observe`` as well (cogmodel/env/engine.py's EXTRA_OBS)."""
    e, c = parse(load_config({"env": env or {}, "cog": cog or {}}))
    return StagHunt(e, c, num_envs, autoreset=autoreset, observe=observe)


def long(*values) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.long)


def centre_action(game: StagHunt) -> int:
    """Gaze action of the centre cell (on an odd grid: holds the first fixation)."""
    return (game.env.height // 2) * game.env.width + game.env.width // 2


def place1(game: StagHunt, a, b, stag, plants, policy: str = "stag", **kwargs):
    """Set the board of a one-game engine from plain (row, col) tuples."""
    assert game.num_envs == 1
    return game.place(
        a_pos=[list(a)],
        b_pos=[list(b)],
        stag=[list(stag)],
        plants=[[list(p) for p in plants]],
        partner_policy=[game.partner_names.index(policy)],
        **kwargs,
    )


def step1(game: StagHunt, move: int, gaze: int | None = None):
    """One step of a one-game engine; gaze defaults to the centre cell (a held fixation on odd grids)."""
    gaze = centre_action(game) if gaze is None else gaze
    return game.step(long(move), long(gaze))


def bfs(height: int, width: int, target, blocked: set) -> dict:
    """Plain-Python breadth-first search: steps from every cell to ``target`` without entering a
    cell of ``blocked`` (the target itself is never blocked). Unreachable cells map to inf."""
    dist = {(r, c): INF for r in range(height) for c in range(width)}
    target = tuple(target)
    dist[target] = 0
    queue = deque([target])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            n = (r + dr, c + dc)
            if n in dist and n not in blocked and n != target and dist[n] == INF:
                dist[n] = dist[(r, c)] + 1
                queue.append(n)
    return dist


def reference_move(height: int, width: int, pos, target, blocked: set) -> int:
    """The move the model's section 1 asks for: a shortest path around ``blocked`` to ``target``, ties
    UP, DOWN, LEFT, RIGHT; the plain Manhattan path (rows first) when walled in; STAND on it."""
    pos, target = tuple(pos), tuple(target)
    if pos == target:
        return STAND
    dist = bfs(height, width, target, blocked)
    best, move = INF, None
    for m in (UP, DOWN, LEFT, RIGHT):
        n = (pos[0] + DELTA[m][0], pos[1] + DELTA[m][1])
        if n in dist and dist[n] < best:
            best, move = dist[n], m
    if move is None:  # walled in
        dr, dc = target[0] - pos[0], target[1] - pos[1]
        return UP if dr < 0 else DOWN if dr > 0 else LEFT if dc < 0 else RIGHT
    return move


def nearest_plant(pos, plants, width: int):
    """Manhattan-nearest plant; ties to the first cell in row-major order."""
    return min((abs(p[0] - pos[0]) + abs(p[1] - pos[1]), p[0] * width + p[1], tuple(p)) for p in plants)[2]


@pytest.fixture
def game():
    """One game at the default config, no autoreset, reset with seed 0."""
    g = make_game(1, autoreset=False)
    g.reset(0)
    return g
