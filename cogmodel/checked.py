"""The results of the apps' checks that the Hydra callback ran, kept for the apps to take instead
of checking again (cogmodel/callback.py says when the callback runs them and why this is safe).

Each result is kept under its app and the job's config as YAML (the composed config without its
``hydra`` node, as the app is given it), so an app takes only the result of its own config; any
job this process did not check (another launcher's process, another sweeper's job, an app's
function called outside Hydra) finds none and checks itself. Loads neither torch nor Gymnasium.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf

T = TypeVar("T")

# (app, the job's config as YAML) -> (the check's result, whether the job's run directory was
# checked moments before the job starts: a single run's, not a multirun job's).
_RESULTS: dict[tuple[str, str], tuple[Any, bool]] = {}


def _entry(app: str, cfg: DictConfig) -> tuple[str, str]:
    return app, OmegaConf.to_yaml(cfg)


def forget() -> None:
    """Drop every kept result (at the start of each Hydra run or multirun, so none outlives it)."""
    _RESULTS.clear()


def record(app: str, cfg: DictConfig, result: Any, guarded: bool) -> None:
    """Keep ``result``, app ``app``'s check of the job config ``cfg``; ``guarded``: its run
    directory was checked moments before the job starts, with nothing run in between."""
    _RESULTS[_entry(app, cfg)] = (result, guarded)


def once(app: str, cfg: DictConfig, check: Callable[[], T], guard: Callable[[T], None] | None = None) -> T:
    """App ``app``'s check of its config ``cfg``, run once: the callback's result where this process
    ran it (taken, so a result is used by one job only), with ``guard`` (the check of what the job
    reads in its run directory) run on it again unless that was checked moments ago; else
    ``check()``, the whole check, here."""
    kept = _RESULTS.pop(_entry(app, cfg), None)
    if kept is None:
        return check()
    result, guarded = kept
    if guard is not None and not guarded:
        guard(result)
    return result
