"""The ledger: trained agents kept in the repository, each with what inference needs of it.

A specialist (trained at one point, no prior), an amortized agent (``experiment=amortized``) or
one fine-tuned at a point (``experiment=finetune``) is added once, from its finished run
directory, and kept in ``ledger/<name>/`` as a run directory of its own, small enough to commit
(about 1 MB)::

    config.yaml          the run's composed config
    model.pt             its final network
    summary.json         its final figures (env steps, wall time, in-training evaluation)
    references.json      the reference players at its config (the observer, the oracle)
    eval.parquet         its in-training evaluations (the learning curve at eval_every)
    entry.json           what the ledger reads of it: kind, point, seed, budget, wall time, return
    eval_steps.parquet   the ledger's evaluation: EPISODES sampled episodes on games seeded
    eval_episodes.parquet  SEED + j (boards no simulation, held-out truth, fit or training
    evaluation.json        evaluation plays), in the evaluation's schema (docs/evaluation.md)
    points/<point>/      an amortized agent's evaluation at every specialist's point, the same way

So any entry is a target for ``cogmodel.infer`` and ``cogmodel.fit`` as it stands, and the
analysis reads the ledger as a directory of runs. The per-step records are kept rather than
features, so that a new summary is computed from them without playing again.

Distances (:func:`distance`) compare two players' mean episode features
(cogmodel/infer/features.py) by the squared Mahalanobis distance of the difference of their
means under the sum of their means' sampling covariances: about the number of features for
two samples of one player, whatever the features' scales.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable
from itertools import combinations
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import load_agent, run_config
from cogmodel.config import NOT_TRAINED
from cogmodel.evaluate.runs import evaluate_runs, point_dir, point_name
from cogmodel.infer.features import FEATURE_GROUPS, episode_features, feature_names
from cogmodel.prior import PRIOR_PARAMS, fixed_values
from cogmodel.schema import ConfigError

ROOT = Path("ledger")  # the ledger's directory, relative to the repository's root
ENTRY = "entry.json"
KEPT = (rundir.CONFIG, rundir.MODEL, rundir.SUMMARY, rundir.REFERENCES, rundir.EVAL)  # of a run, kept whole
KINDS = ("specialist", "amortized", "finetuned")
EPISODES = 500  # per evaluation: the size of a target the docs measure inference on
SEED = 3_000_000_000  # first game seed: past simulations (2e9 on), held-out truths (2.5e9 on), fits (1e9 on)
NUM_ENVS = 250  # games stepped together in an evaluation (which episodes are played depends on it)
PARTNERS = ("stag", "plant")  # A's policies of the prior's mixes: the features' one-hot
POINT = ("rho_ocular", "rho_smear", "fixation_ms", "p_stag")  # the prior's varied parameters, as entries name them


def evaluation_settings(episodes: int = EPISODES) -> dict:
    """The ledger's evaluation settings (the evaluate app's): ``episodes`` sampled episodes on games
    seeded :data:`SEED` + j. Entries evaluated at other settings are refused, never mixed."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"--episodes = {episodes!r} is invalid: allowed an integer >= 1")
    return {"episodes": episodes, "policy": "sampled", "seed": SEED, "num_envs": NUM_ENVS}


def describe(run_dir: Path) -> dict:
    """What the ledger records of a finished run: its kind (:data:`KINDS`), point (the prior's
    varied parameters at the run's own values; an amortized agent has none), seed, budget (env
    steps), wall time (s) and returns. Refused, naming the run: an unfinished run, and a run of no
    kind (trained over a prior without being told its parameters)."""
    if not (run_dir / rundir.SUMMARY).is_file() or not (run_dir / rundir.MODEL).is_file():
        raise ConfigError(
            f"run '{run_dir}' is invalid: it lacks {rundir.SUMMARY} or {rundir.MODEL}; allowed a finished "
            "training run directory (python -m cogmodel.train)"
        )
    cfg, run = run_config(run_dir)
    if run.train.init is not None:
        kind = "finetuned"  # trained on at one point from another's network (experiment=finetune)
    elif run.prior is None:
        kind = "specialist"
    elif run.agent.conditioned:
        kind = "amortized"
    else:
        raise ConfigError(
            f"run '{run_dir}' is invalid: it was trained over a prior without being told its parameters; "
            f"allowed a specialist (no prior), an amortized agent (experiment=amortized) or a fine-tuned one "
            f"(experiment=finetune), one of {list(KINDS)}"
        )
    summary = json.loads((run_dir / rundir.SUMMARY).read_text())
    values = dict(zip(PRIOR_PARAMS, fixed_values(run.env, run.cog)))
    return {
        "kind": kind,
        "point": None if kind == "amortized" else {n: values[n] for n in POINT},
        "seed": run.seed,
        "env_steps": summary["env_steps"],
        "wall_s": summary["wall_s"],
        "eval_return": summary["eval_return"],
    }


def default_name(entry: dict) -> str:
    """``<kind>_<point>_seed-<seed>_steps-<env steps>`` (the point as evaluate's point directories
    name it; an amortized agent has none), a name any app's key takes unquoted."""
    point = f"{point_name(entry['point'])}_" if entry["point"] else ""
    return f"{entry['kind']}_{point}seed-{entry['seed']}_steps-{entry['env_steps']}"


def entries(root: Path = ROOT) -> list[Path]:
    """Every entry of the ledger at ``root``, sorted by name (none: an empty list)."""
    return sorted(p.parent for p in root.glob(f"*/{ENTRY}")) if root.is_dir() else []


def read_entry(entry_dir: Path) -> dict:
    return json.loads((entry_dir / ENTRY).read_text())


def add(runs: Iterable[Path], root: Path = ROOT, name: str | None = None) -> list[Path]:
    """Keep each finished run of ``runs`` in the ledger at ``root``; returns the entries written.
    Every run is checked before any is copied: a name already in the ledger is refused unless it
    holds this very network (then it is left as it is), since an entry is never overwritten."""
    runs = list(runs)
    if name is not None and len(runs) != 1:
        raise ConfigError(f"--name = {name!r} is invalid: allowed with one run only (given {len(runs)})")
    plan = []
    for run_dir in runs:
        entry = describe(run_dir)
        load_agent(run_dir)  # its network loads: a truncated model.pt is refused before anything is copied
        out = root / (name or default_name(entry))
        if out.exists():
            same = (out / rundir.MODEL).is_file() and (out / rundir.MODEL).read_bytes() == (
                run_dir / rundir.MODEL
            ).read_bytes()
            if not same:
                raise ConfigError(
                    f"run '{run_dir}' cannot be added: {out} holds another agent, never overwritten; allowed "
                    "another name (--name)"
                )
            continue
        plan.append((run_dir, out, entry))
    for run_dir, out, entry in plan:
        tmp = out.with_name(out.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)  # a copy a crash broke off
        tmp.mkdir(parents=True)
        for kept in KEPT:
            if (run_dir / kept).is_file():
                shutil.copy2(run_dir / kept, tmp / kept)
        rundir.write_json(entry, tmp / ENTRY)
        tmp.rename(out)  # whole or not at all
    return [out for _, out, _ in plan]


def evaluate(root: Path = ROOT, settings: dict | None = None) -> list[Path]:
    """Evaluate every entry not yet evaluated at ``settings`` (default: :func:`evaluation_settings`):
    each at its own point, and each amortized agent also at every specialist's point of the ledger
    (``<entry>/points/<point>/``), so the simulator's play sits beside each specialist's. Returns
    the directories written."""
    settings = settings or evaluation_settings()
    found = entries(root)
    written = evaluate_runs(found, settings)
    points = {json.dumps(e["point"]): e["point"] for e in map(read_entry, found) if e["point"]}
    for entry_dir in found:
        if read_entry(entry_dir)["kind"] == "amortized":
            for point in points.values():
                written += evaluate_runs([entry_dir], settings, point=point)
    return written


def table(root: Path = ROOT) -> pd.DataFrame:
    """One row per entry: its name, kind, point, seed, budget (env steps), wall time (min), the
    training's final sampled return, and the episodes of the ledger's evaluation (0: none yet)."""
    rows = []
    for entry_dir in entries(root):
        e = read_entry(entry_dir)
        done = entry_dir / rundir.SETTINGS
        rows.append(
            {
                "name": entry_dir.name,
                "kind": e["kind"],
                **{n: (e["point"] or {}).get(n, np.nan) for n in POINT},
                "seed": e["seed"],
                "env_steps": e["env_steps"],
                "wall_min": round(e["wall_s"] / 60, 1),
                "eval_return": round(e["eval_return"], 3),
                "evaluated": json.loads(done.read_text())["episodes"] if done.is_file() else 0,
            }
        )
    return pd.DataFrame(
        rows, columns=["name", "kind", *POINT, "seed", "env_steps", "wall_min", "eval_return", "evaluated"]
    )


def features(play_dir: Path, partners: tuple[str, ...]) -> pd.DataFrame:
    """The episode features (every group of cogmodel/infer/features.py) of the evaluation in
    ``play_dir``, A's policy one-hot over ``partners``."""
    cfg, run = run_config(play_dir)
    steps = rundir.read_table(play_dir / rundir.STEPS)
    return episode_features(steps, run.env, partners, str(play_dir))[
        list(feature_names(tuple(FEATURE_GROUPS), partners))
    ]


def distance(a: pd.DataFrame, b: pd.DataFrame) -> tuple[float, int]:
    """(d2, features): the squared Mahalanobis distance between the mean features of episodes
    ``a`` and ``b`` (one row per episode, the same columns), under the sum of the two means'
    sampling covariances (each sample's covariance over its size); a feature constant in both
    is left out. About the number of features for two samples of one player."""
    x, y = a.to_numpy(np.float64), b.to_numpy(np.float64)
    keep = (x.var(0) > 1e-12) | (y.var(0) > 1e-12)
    x, y = x[:, keep], y[:, keep]
    cov = np.atleast_2d(np.cov(x, rowvar=False)) / len(x) + np.atleast_2d(np.cov(y, rowvar=False)) / len(y)
    diff = x.mean(0) - y.mean(0)
    return float(diff @ np.linalg.lstsq(cov, diff, rcond=None)[0]), int(keep.sum())


def trained_as(entry_dir: Path) -> str:
    """What an entry's agent was trained as, but for its seed: its config without the seed and the
    keys that do not change what is trained (config.NOT_TRAINED), as sorted JSON. Entries that
    differ in their seed alone are seeds of one specialist."""
    plain = OmegaConf.to_container(run_config(entry_dir)[0], resolve=True)
    flat = pd.json_normalize(plain, sep=".").iloc[0].to_dict()
    kept = {k: v for k, v in flat.items() if k != "seed" and k not in NOT_TRAINED}
    return json.dumps(kept, sort_keys=True, default=str)


def distances(root: Path = ROOT) -> pd.DataFrame:
    """Per specialist (its entries that differ in their seed alone, :func:`trained_as`): each pair
    of its seeds' squared distance (:func:`distance`, ``kind`` seeds), each seed's from every
    amortized entry's play at its point (``kind`` amortized, where that entry is evaluated there),
    and from every fine-tuned entry at its point (``kind`` finetuned). One row per pair."""
    evaluated = [d for d in entries(root) if (d / rundir.SETTINGS).is_file()]
    groups: dict[str, list[Path]] = {}
    for d in evaluated:
        if read_entry(d)["kind"] == "specialist":
            groups.setdefault(trained_as(d), []).append(d)
    amortized = [d for d in evaluated if read_entry(d)["kind"] == "amortized"]
    finetuned = [d for d in evaluated if read_entry(d)["kind"] == "finetuned"]
    rows = []
    for members in sorted(groups.values()):
        e = read_entry(members[0])
        point, steps = point_name(e["point"]), e["env_steps"]
        feats = {d: features(d, PARTNERS) for d in members}
        pairs = [("seeds", a, b, feats[b]) for a, b in combinations(members, 2)]
        for sim in amortized:
            at = point_dir(sim, e["point"])
            if (at / rundir.SETTINGS).is_file():
                played = features(at, PARTNERS)
                pairs += [("amortized", d, sim, played) for d in members]
        for tuned in finetuned:
            if point_name(read_entry(tuned)["point"]) == point:
                played = features(tuned, PARTNERS)
                pairs += [("finetuned", d, tuned, played) for d in members]
        for kind, a, b, fb in pairs:
            d2, n = distance(feats[a], fb)
            rows.append(
                {"point": point, "env_steps": steps, "kind": kind, "a": a.name, "b": b.name, "d2": d2, "features": n}
            )
    return pd.DataFrame(rows, columns=["point", "env_steps", "kind", "a", "b", "d2", "features"])
