"""What a run asks of this machine, checked before any work: the memory its largest buffers
need (a lower bound, bytes, each part with the keys that size it) and its CPU threads.

A multirun job that a launcher sends to Slurm runs on a node that gives it what the launcher
asks for, not on this machine: while :func:`job_gets` holds a job's request (the Hydra
callback sets it from the job's ``hydra.launcher``, cogmodel/callback.py), its threads are
checked against ``hydra.launcher.cpus_per_task`` and its memory against
``hydra.launcher.mem_gb``, each where the launcher sets it."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

from cogmodel.agent.model import tile_shape
from cogmodel.config import RunConfig
from cogmodel.env.sprites import N_TYPES, SUPERSAMPLE
from cogmodel.schema import ConfigError, bad, integer

GIB = 2**30
FLOAT = 4  # bytes of a float32 or int32, the tensors' type
LONG = 8  # bytes of an int64 or float64
PLAY_COLUMNS = 6  # play()'s per-episode arrays (cogmodel/episodes.py), 8 bytes each
MIN_STEP_COLUMNS = 40  # the least columns of an evaluation's per-step row (cogmodel/evaluate/records.py), 8 bytes each


# The Slurm job's request being checked against (hydra.launcher's keys -> their values), or None:
# this machine's. A context variable, so a check outside job_gets never sees a job's request.
_REQUEST: ContextVar[Mapping[str, int] | None] = ContextVar("cogmodel_job_request", default=None)
CPUS, MEM = "cpus_per_task", "mem_gb"
SLURM_CORES = "the cores each Slurm job gets"
SLURM_MEMORY = "the memory each Slurm job gets, GiB as Slurm counts GB"


@contextmanager
def job_gets(request: Mapping[str, Any]) -> Iterator[None]:
    """Check against ``request`` (``cpus_per_task`` and/or ``mem_gb``, as hydra.launcher sets
    them for Slurm) instead of this machine, inside the block; a key it lacks stays this
    machine's. Each value must be a positive integer (refused naming its key)."""
    for key in request:
        integer(request, "hydra.launcher", key, 1)
    token = _REQUEST.set(dict(request))
    try:
        yield
    finally:
        _REQUEST.reset(token)


def _requested(key: str) -> int | None:
    request = _REQUEST.get()
    return None if request is None else request.get(key)


def machine_bytes() -> int:
    """This machine's physical memory, bytes."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def threads_of(cfg: Any, key: str) -> int:
    """A ``threads`` key: at least 1, at most this machine's CPUs, or the job's
    ``hydra.launcher.cpus_per_task`` under :func:`job_gets` (more only oversubscribe them)."""
    section, _, name = key.rpartition(".")
    values = cfg[section] if section else cfg
    cpus = _requested(CPUS)
    if cpus is None:
        return integer(values, section, name, 1, os.cpu_count() or 1)
    threads = integer(values, section, name, 1)
    if threads > cpus:
        raise bad(key, threads, f"at most hydra.launcher.{CPUS} = {cpus} ({SLURM_CORES})")
    return threads


def game_bytes(run_env, cog, num_envs: int) -> dict[str, tuple[int, str]]:
    """The engine's largest allocations, bytes, each with the keys that size it: the sprites
    (drawn in float64 at SUPERSAMPLE**2 sub-px per px: two coordinate grids and an RGB image),
    the glimpse pyramid's tables (every type at every level, RGB float32) and one step's
    pyramid of every game (patches and their gather index)."""
    sub = (run_env.cell_px * SUPERSAMPLE) ** 2
    return {
        "the cell sprites": (5 * LONG * sub, "env.cell_px"),
        "the glimpse tables": (cog.n_scales * N_TYPES * run_env.cell_px**2 * 3 * FLOAT, "env.cell_px, cog.n_scales"),
        "one step's glimpses": (
            num_envs * cog.n_scales * cog.patch_px**2 * (3 * FLOAT + 2 * FLOAT),
            "cog.n_scales, cog.patch_px, num_envs",
        ),
    }


def memory_needed(run: RunConfig) -> dict[str, tuple[int, str]]:
    """A training run's largest allocations, bytes, each with the keys that size it: a lower
    bound (each buffer counted once, no framework overhead), so a run refused for it cannot fit.
    The rollout's encoder inputs (rollout_steps x num_envs observations), the gaze head's
    logits, log-probabilities and gradient over one minibatch, the spatiotopic remapping of one
    step (per game, scale and cell: colour, coverage and the tile), and the network's weights
    with their gradient and Adam's two moments."""
    tr, env, agent = run.train, run.env, run.agent
    n_tiles, tile_values = tile_shape(env, run.cog, agent)
    steps = tr.rollout_steps * tr.num_envs
    minibatch = -(-steps // tr.minibatches)
    weights = (n_tiles * tile_values if agent.view == "board" else tile_values) * agent.channels
    weights += n_tiles * agent.channels * agent.hidden + 4 * agent.memory * (agent.hidden + agent.memory)
    weights += agent.memory * (env.n_cells + 16)
    need = game_bytes(env, run.cog, tr.num_envs)
    need.update(
        {
            "the rollout's encoder inputs": (
                steps * n_tiles * tile_values * FLOAT,
                "train.rollout_steps, train.num_envs, env.width, env.height, cog.n_scales",
            ),
            "the gaze head over a minibatch": (
                3 * minibatch * env.n_cells * FLOAT,
                "env.width, env.height, train.rollout_steps, train.num_envs",
            ),
            "the network and Adam's moments": (
                4 * weights * FLOAT,
                "env.width, env.height, agent.hidden, agent.memory",
            ),
            "the evaluation's episodes": (3 * tr.eval_episodes * PLAY_COLUMNS * LONG, "train.eval_episodes"),
        }
    )
    if agent.view == "glimpse":
        need["one step's spatiotopic remapping"] = (
            tr.num_envs * run.cog.n_scales * env.n_cells * 12 * FLOAT,
            "env.width, env.height, cog.n_scales, train.num_envs",
        )
    return need


def check_memory(need: dict[str, tuple[int, str]]) -> None:
    """Refuse ``need`` (what -> (bytes, keys)) when its sum exceeds this machine's memory, or
    the job's ``hydra.launcher.mem_gb`` under :func:`job_gets`; the message gives the estimate
    in GiB and names the keys of its largest part."""
    mem_gb = _requested(MEM)
    # Slurm reads --mem=<n>GB in units of 1024 MB, so mem_gb counts GiB
    total, have = sum(b for b, _ in need.values()), machine_bytes() if mem_gb is None else mem_gb * GIB
    if total > have:
        what, (size, keys) = max(need.items(), key=lambda kv: kv[1][0])
        if mem_gb is None:
            where, allowed = f"this machine's {have / GIB:.3g} GiB", "values whose buffers fit"
        else:
            where = f"hydra.launcher.{MEM} = {mem_gb} ({SLURM_MEMORY})"
            allowed = f"values whose buffers fit, or a larger hydra.launcher.{MEM}"
        raise ConfigError(
            f"config key(s) {keys} ask for about {total / GIB:.3g} GiB of memory at least "
            f"({what}: {size / GIB:.3g} GiB), more than {where}: allowed {allowed}"
        )


def check_evaluation_memory(run: RunConfig, episodes: int, num_envs: int, keys: str) -> None:
    """An evaluation of ``episodes`` episodes of ``run``'s game, ``num_envs`` games at a time,
    with its per-step records (``keys``: the settings that size them, for the message)."""
    need = game_bytes(run.env, run.cog, min(num_envs, episodes))
    need["the per-step records"] = (episodes * MIN_STEP_COLUMNS * LONG, keys)
    check_memory(need)
