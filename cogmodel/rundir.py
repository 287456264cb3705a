"""A run directory: the name of every file in it, finding runs, refusing to overwrite, atomic writes.

Every package reads and writes run directories through these names. Layout (every file written
whole to a temporary name, then renamed, so a crash never leaves a half-written file behind)::

    config.yaml            the composed config, resolved
    references.json        the reference players' evaluation at this config (once per run)
    metrics.parquet        one row per update
    eval.parquet           one row per in-training evaluation and mode (greedy, sampled)
    checkpoint.pt          everything needed to go on: network, optimiser, games, memories, RNG
    model.pt               the final network's weights with its config
    summary.json           the final figures; its presence marks a finished run
    tb/                    TensorBoard event files (train.tensorboard; cogmodel/train/scalars.py)
    eval_steps.parquet     the evaluate app's one row per step (cogmodel/evaluate/records.py)
    eval_episodes.parquet  the evaluate app's one row per episode
    evaluation.json        the settings those two were made with; written last, it marks them complete
    points/<name>/         those three at another point of the run's prior, beside its config.yaml there
    points/index.json      each point directory's name (rho_ocular-0.05_p_stag-0.7) -> the point's values

The baselines app's directory holds ``baselines.json`` and ``board.png``.
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
import os
import re
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cogmodel.config import FREE_KEYS
from cogmodel.migrate import backfill
from cogmodel.schema import ConfigError

CONFIG, REFERENCES, METRICS, EVAL = "config.yaml", "references.json", "metrics.parquet", "eval.parquet"
CHECKPOINT, MODEL, SUMMARY, TENSORBOARD = "checkpoint.pt", "model.pt", "summary.json", "tb"
STEPS, EPISODES, SETTINGS = "eval_steps.parquet", "eval_episodes.parquet", "evaluation.json"
BASELINES, BOARD = "baselines.json", "board.png"
RESULTS = (METRICS, EVAL, CHECKPOINT, MODEL, SUMMARY)  # a training's results: never overwritten


def find_runs(roots: Iterable[str | Path], holding: str = METRICS) -> list[Path]:
    """Run directories at or below each of ``roots``, sorted, each once: those holding
    ``config.yaml`` beside ``holding`` (``metrics.parquet``: every training, finished or not;
    ``model.pt``: the finished ones, which the evaluate app plays). A run is found by what it
    holds, never by its path's shape, so single runs, multiruns and directories of both alike."""
    found: set[Path] = set()
    for root in map(Path, roots):
        if not root.exists():
            raise FileNotFoundError(f"{root} does not exist: give run directories or directories above them")
        found.update(p.parent for p in root.glob(f"**/{holding}") if (p.parent / CONFIG).is_file())
    return sorted(found)


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def save(obj: Any, path: Path) -> None:
    """``torch.save`` to ``path`` atomically, every tensor in ``obj`` as a CPU copy, so that a
    machine without the device it was made on loads it."""
    import torch  # here, so that naming a run's files does not load torch

    from cogmodel.device import to_cpu

    _atomic(path, lambda tmp: torch.save(to_cpu(obj), tmp))


def write_json(obj: Any, path: Path) -> None:
    _atomic(path, lambda tmp: tmp.write_text(json.dumps(obj, indent=2)))


def write_config(cfg: Any, path: Path) -> None:
    """A config (a mapping or DictConfig) as resolved YAML, atomically."""
    _atomic(path, lambda tmp: OmegaConf.save(OmegaConf.create(cfg), tmp, resolve=True))


def read_config(path: Path) -> Any:
    """A saved config (a run's or a session's ``config.yaml``), with the keys added since it was
    written at the values it ran at (:func:`cogmodel.migrate.backfill`)."""
    cfg = OmegaConf.load(path)
    return backfill(cfg) if isinstance(cfg, DictConfig) else cfg


def write_table(rows: list[dict[str, Any]] | pd.DataFrame, path: Path) -> None:
    """Rows (or a table) as a Parquet table, atomically."""
    _atomic(path, lambda tmp: pd.DataFrame(rows).to_parquet(tmp, index=False))


def read_table(path: Path) -> pd.DataFrame:
    """A Parquet table that a running training may be replacing (``write_table``), read from
    the bytes of one open: a read by path once raced the replacement ("Page was smaller than
    expected"), while one open sees one version of the file."""
    return pd.read_parquet(io.BytesIO(Path(path).read_bytes()))


def write_csv(table: pd.DataFrame, path: Path) -> None:
    """A table as CSV, atomically (for people and spreadsheets)."""
    _atomic(path, lambda tmp: table.to_csv(tmp, index=False))


def _comparable(cfg: dict) -> dict:
    cfg = json.loads(json.dumps(cfg))
    for key in FREE_KEYS:
        section, _, name = key.rpartition(".")
        cfg.get(section, {}).pop(name, None)
    return cfg


def differences(a: Any, b: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(key, saved value, value now) of every leaf where ``a`` (saved) and ``b`` (now) differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str) for d in differences(a.get(k), b.get(k), f"{prefix}{k}.")]
    return [] if a == b else [(prefix[:-1], a, b)]


def one_line(error: BaseException, limit: int = 200) -> str:
    """An exception as ``Type: message`` on one line (torch's messages span several), cut at ``limit``."""
    return f"{type(error).__name__}: {' '.join(str(error).split())[:limit]}"


def refused(key: str, value: Any, why: str) -> ConfigError:
    """A command that cannot go on in an existing directory: ``config key '<key>' = <value>
    cannot go on: <why>``, ``why`` naming the file."""
    return ConfigError(f"config key '{key}' = {value!r} cannot go on: {why}")


def check_run(run_dir: Path, cfg: dict, resume: bool) -> dict | None:
    """Whether a run of ``cfg`` (a plain, resolved config) may go on in ``run_dir``, read without
    writing anything; returns the checkpoint to go on from, or None for a fresh start.

    Refused, naming the file, the key and the value: a directory holding results unless
    ``resume`` (results are never overwritten); a resumed run whose config differs from the
    saved one but for the keys that do not change what it computes
    (:data:`cogmodel.config.FREE_KEYS`), or whose saved config is missing or unreadable while it
    holds results; a checkpoint that cannot be loaded; a finished run's unreadable
    ``summary.json``. Resuming a directory with no checkpoint yet (a run that crashed before its
    first one) starts afresh; resuming a finished run at its saved config returns None, and
    :func:`finished` gives its summary: the run is left as it is.
    """
    found = [name for name in RESULTS if (run_dir / name).exists()]
    if not resume:
        if SUMMARY in found:
            raise refused(
                "train.resume",
                False,
                f"{run_dir / SUMMARY} marks a finished run: {run_dir} already holds results "
                f"({', '.join(found)}), never overwritten; choose another hydra.run.dir for a new run",
            )
        if found:
            raise refused(
                "train.resume",
                False,
                f"{run_dir / found[0]} already holds results ({', '.join(found)}), never overwritten: "
                f"choose another hydra.run.dir, or set train.resume=true to continue its last checkpoint",
            )
        return None
    path = run_dir / CONFIG
    if not path.exists():
        if found:
            raise refused(
                "train.resume",
                True,
                f"{path} is missing, so the config that {', '.join(found)} were trained at is unknown: "
                f"put the run's config back there, or remove its results to train {run_dir} from the start",
            )
        return None
    try:
        saved = OmegaConf.to_container(read_config(path), resolve=True)
        if not isinstance(saved, dict):
            raise TypeError(f"it holds {type(saved).__name__}, not a mapping")
    except Exception as error:
        raise refused("train.resume", True, f"{path} is not a readable config ({one_line(error)})") from None
    diff = differences(_comparable(saved), _comparable(cfg))
    if diff:
        (key, was, now), rest = diff[0], diff[1:]
        others = "".join(f"; {k} = {n!r}, saved {w!r}" for k, w, n in rest)
        raise refused(
            key,
            now,
            f"{path} holds the run being resumed, saved with {key} = {was!r}{others}: a resumed run keeps "
            f"its saved config (but {', '.join(FREE_KEYS)}); allowed the saved values, or another "
            f"hydra.run.dir for a new run",
        )
    if SUMMARY in found:  # finished at this config: nothing to load, nothing to write
        _summary(run_dir)
        return None
    if not (run_dir / CHECKPOINT).exists():
        return None
    import torch  # here, so that naming a run's files does not load torch

    try:
        return torch.load(run_dir / CHECKPOINT, weights_only=False, map_location="cpu")
    except Exception as error:  # truncated or foreign: name the file, whatever torch says
        raise refused(
            "train.resume",
            True,
            f"{run_dir / CHECKPOINT} cannot be loaded ({one_line(error)}); it is truncated or not a "
            f"checkpoint. Remove it to train {run_dir} from the start",
        ) from None


@contextmanager
def writing(run_dir: Path) -> Iterator[None]:
    """Hold ``run_dir`` (created here) for this process while it writes it: another process that
    reaches it meanwhile is refused before it writes anything. Two runs started within the same
    second share ``runs/train/<date_time>``, and each would pass the check for results while the
    directory is still empty. The lock (flock on the directory) goes with the process, so a
    crashed run's directory is free to resume at once."""
    run_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(run_dir, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise refused(
            "hydra.run.dir",
            str(run_dir),
            "another run is writing that directory right now (two runs started within the same second share "
            "runs/train/<date_time>): choose another hydra.run.dir",
        ) from None
    try:
        yield
    finally:
        os.close(fd)


def prepare(run_dir: Path, cfg: dict, resume: bool) -> dict | None:
    """Make ``run_dir`` ready for a run of ``cfg`` (a plain, resolved config) and return the
    checkpoint to go on from, or None for a fresh start: :func:`check_run` (which the train
    app's check also runs before Hydra writes anything), then the directory and its
    ``config.yaml`` written."""
    checkpoint = check_run(run_dir, cfg, resume)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_config(cfg, run_dir / CONFIG)
    return checkpoint


def _summary(run_dir: Path) -> dict:
    path = run_dir / SUMMARY
    try:
        summary = json.loads(path.read_text())
        if not isinstance(summary, dict):
            raise TypeError(f"it holds {type(summary).__name__}, not a mapping")
    except Exception as error:
        raise refused(
            "train.resume",
            True,
            f"{path} is not a readable summary ({one_line(error)}); remove it to go on from {run_dir / CHECKPOINT}",
        ) from None
    return summary


def finished(run_dir: Path, cfg: dict, resume: bool) -> dict | None:
    """The saved summary of a finished run that a resume leaves as it is, or None where there is
    work to do. With ``resume``, a ``run_dir`` holding ``summary.json`` at ``cfg``'s config (a
    plain, resolved config; :func:`check_run` refuses another) is done: a sweep rerun into its
    own directory with ``train.resume=true`` returns each finished job's summary and writes
    nothing there, resumes the killed ones and starts the missing ones."""
    if not (resume and (run_dir / SUMMARY).exists()):
        return None
    check_run(run_dir, cfg, resume)
    return _summary(run_dir)


# A multirun job's directory name (conf/hydra/default.yaml's hydra.sweep.subdir), from its
# overrides. Hydra's own ``override_dirname`` keeps ``=``, ``,``, braces and slashes, which the
# override grammar or the file system read otherwise; these names pass both unquoted.
UNSAFE = re.compile(r"[^A-Za-z0-9._+@-]+")
NAME_CHARS = 120  # past this, a name is cut and told apart by its hash (file systems allow 255 bytes)


def _text(value: Any) -> str:
    """An override's value as one text whatever way it was written (``0.5`` and ``5e-1``,
    ``'a'`` and ``a``)."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_text(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ",".join(map(_text, value)) + "]"
    return str(value)


def job_dir(overrides: Iterable[str]) -> str:
    """A multirun job's directory name from its command-line overrides (Hydra's
    ``hydra.overrides.task``): ``key-value`` for each, sorted by key and joined by ``_``
    (``experiment-smoke_seed-0``), each value as Hydra's grammar reads it (``lr=1e-4`` is
    ``lr-0.0001``, ``'a'`` is ``a``), the last of a repeated key, and without the keys that do not change what
    a run computes (:data:`cogmodel.config.FREE_KEYS`, so ``train.resume=true`` finds the same
    directory). Characters outside ``[A-Za-z0-9._+@-]`` become ``-`` and the name then ends in
    ``-`` and 8 hex digits of the overrides' SHA-1, as does a name cut at :data:`NAME_CHARS`
    characters; a job without overrides is ``defaults``. The name depends on the job's own
    overrides alone, so narrowing or widening a sweep leaves every job's directory where it was."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    items: dict[str, str] = {}
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        key = override.get_key_element()
        if key.lstrip("+~") not in FREE_KEYS:
            items[key] = _text(override.value())
    if not items:
        return "defaults"
    exact = "\n".join(f"{k}={v}" for k, v in sorted(items.items()))
    name = "_".join(f"{UNSAFE.sub('-', k)}-{UNSAFE.sub('-', v).strip('-')}" for k, v in sorted(items.items()))
    if name == "_".join(f"{k}-{v}" for k, v in sorted(items.items())) and len(name) <= NAME_CHARS:
        return name
    return f"{name[:NAME_CHARS].rstrip('-_')}-{hashlib.sha1(exact.encode()).hexdigest()[:8]}"


OmegaConf.register_new_resolver("cogmodel.job_dir", lambda overrides: job_dir(overrides), replace=True)
