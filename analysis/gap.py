"""``python -m analysis.gap AMORTIZED_RUN SPECIALISTS ... [--out DIR]``: the amortization gap.

An amortized agent (``python -m cogmodel.train experiment=amortized``) is compared with
specialists, agents trained at one point each (``make sweep SWEEP=gap``: the default point and
three corners of conf/prior/default.yaml, 3 seeds each). The specialists under ``SPECIALISTS``
are grouped by their point: their ``cog`` values and the stag share of A's mix. At each point
the amortized agent is evaluated there (``<run>/points/<name-value_...>/``, as
``python -m cogmodel.evaluate`` does), and every specialist at its own point, with
conf/evaluate.yaml's settings (1,000 sampled episodes on the evaluation boards; ``--episodes``
changes the count). Evaluations already made with those settings are reused.

One row per point (``gap.csv``; ``gap.json`` adds the settings and the runs):

- ``amortized_return``, ``specialist_return`` (the specialists' mean) and ``return_gap``, the
  specialists' mean minus the amortized agent's (negative: the amortized agent does better);
- ``disc_amortized``: the mean of the fit's discrepancy (cogmodel/infer/summaries.py, per-step
  statistics) of the amortized agent's play, as the model, against each specialist's, as the
  target; ``disc_seeds``: the mean over ordered pairs of specialists of one against the other;
  ``ratio``: the first over the second;
- ``return_ok`` (``return_gap`` at most :data:`RETURN_GOAL`) and ``ratio_ok`` (``ratio`` at most
  :data:`RATIO_GOAL`): the amortized agent's goals.

A point needs at least two specialists (the seed-to-seed figure), and each must lie inside the
amortized run's prior; both are checked before any evaluation. ``--out`` (default
``<amortized run>/gap``) that holds a gap of other runs or settings is refused unless
``--replace``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path
from statistics import mean

import pandas as pd
import torch
from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.agent.load import run_config
from cogmodel.config import parse
from cogmodel.evaluate.runs import check_point, evaluate_runs, point_dir, point_name, settings_of, trained_runs
from cogmodel.infer.summaries import discrepancy, statistics
from cogmodel.infer.target import read_target
from cogmodel.prior import PRIOR_PARAMS, fixed_values
from cogmodel.schema import CONF_DIR, ConfigError

RETURN_GOAL = 0.15  # the amortized return within this of the specialists' mean
RATIO_GOAL = 1.5  # the amortized discrepancy at most this times the seed-to-seed one
GAP_CSV, GAP_JSON = "gap.csv", "gap.json"


def group_specialists(amortized: Path, specialists: list[Path]) -> dict[str, tuple[dict[str, float], list[Path]]]:
    """{point name: (point, its specialists)}, in the order first found. Checked before any
    work: the amortized run has a prior, no specialist has one, every specialist's whole point
    lies inside the amortized run's prior, and every point has at least two specialists."""
    run = run_config(amortized)[1]
    if run.prior is None or not run.agent.conditioned:
        raise ConfigError(
            f"{amortized} is not an amortized run (a prior and agent.conditioned): allowed a run of "
            "python -m cogmodel.train experiment=amortized"
        )
    varying = run.prior.varying
    groups: dict[str, tuple[dict[str, float], list[Path]]] = {}
    for spec in specialists:
        if spec.resolve() == amortized.resolve():
            continue  # a directory above both: the amortized run is no specialist of its own
        spec_cfg = run_config(spec)[0]
        if spec_cfg.get("prior") is not None:
            raise ConfigError(
                f"{spec} was trained over a prior, not at one point: allowed specialists, runs trained "
                "without a prior (make sweep SWEEP=gap)"
            )
        mix = {k for k, p in spec_cfg.env.partner_mix.items() if p is not None}  # null: out of play
        if not mix <= {"stag", "plant"}:
            raise ConfigError(
                f"specialist {spec} has env.partner_mix over {sorted(mix)}: allowed a mix of 'stag' and "
                "'plant' only, which p_stag describes"
            )
        whole = dict(zip(PRIOR_PARAMS, fixed_values(*parse(spec_cfg))))
        check_point(amortized, whole)  # refuses a specialist outside the prior, naming what is outside
        point = {name: whole[name] for name in varying}  # as cogmodel.evaluate names the point
        groups.setdefault(point_name(point), (point, []))[1].append(spec)
    if not groups:
        raise ConfigError(
            "no specialist runs were given: allowed directories holding runs trained at one point "
            "(make sweep SWEEP=gap)"
        )
    alone = {name: [str(r) for r in runs] for name, (_, runs) in groups.items() if len(runs) < 2}
    if alone:
        raise ConfigError(
            f"points with a single specialist have no seed-to-seed discrepancy: {alone}; allowed "
            "at least two specialists (seeds) per point"
        )
    return groups


def _records(run_dir: Path) -> tuple[pd.DataFrame, float]:
    """(the fit's statistics of a run's evaluation, its mean return)."""
    steps, episodes = read_target(run_dir / rundir.STEPS)
    return statistics(steps, episodes), float(episodes["return"].mean())


def gap_rows(amortized: Path, groups: dict, settings: dict) -> list[dict]:
    """Evaluate what needs it, then one row per point (module docstring)."""
    for point, specs in groups.values():
        evaluate_runs(specs, settings)
        evaluate_runs([amortized], settings, point=point)
    rows = []
    for name, (point, specs) in groups.items():
        am_stats, am_return = _records(point_dir(amortized, point))
        spec = [_records(s) for s in specs]
        disc_am = [discrepancy(am_stats, target) for target, _ in spec]
        disc_seeds = [discrepancy(model, target) for (model, _), (target, _) in itertools.permutations(spec, 2)]
        spec_return = mean(r for _, r in spec)
        ratio = mean(disc_am) / mean(disc_seeds)
        rows.append(
            {
                "point": name,
                **point,
                "specialists": len(specs),
                "amortized_return": am_return,
                "specialist_return": spec_return,
                "specialist_returns": [r for _, r in spec],
                "return_gap": spec_return - am_return,
                "disc_amortized": mean(disc_am),
                "disc_amortized_each": disc_am,
                "disc_seeds": mean(disc_seeds),
                "ratio": ratio,
                "return_ok": spec_return - am_return <= RETURN_GOAL,
                "ratio_ok": ratio <= RATIO_GOAL,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("amortized", type=Path, help="the amortized training run (experiment=amortized)")
    parser.add_argument(
        "specialists",
        type=Path,
        nargs="+",
        help="runs trained at one point each, or directories above them (a make sweep SWEEP=gap multirun)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="where gap.csv and gap.json go (default: <amortized run>/gap)"
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="evaluation episodes per agent and point (default: conf/evaluate.yaml's)",
    )
    parser.add_argument("--replace", action="store_true", help="replace a gap of other runs or settings in --out")
    args = parser.parse_args(argv)
    cfg = OmegaConf.load(CONF_DIR / "evaluate.yaml")
    cfg.run = str(args.amortized)
    if args.episodes is not None:
        cfg.episodes = args.episodes
    try:
        settings = settings_of(cfg)
        amortized = trained_runs(args.amortized)
        if len(amortized) != 1:
            raise ConfigError(f"'{args.amortized}' holds {len(amortized)} trained runs: allowed one amortized run")
        amortized = amortized[0]
        specialists = sorted({r for root in args.specialists for r in trained_runs(root)})
        groups = group_specialists(amortized, specialists)
        out = args.out or amortized / "gap"
        made = {
            "amortized": str(amortized),
            "specialists": [str(r) for _, runs in groups.values() for r in runs],
            "settings": settings,
        }
        before = out / GAP_JSON
        if before.is_file() and not args.replace:
            old = json.loads(before.read_text())
            if {k: old.get(k) for k in made} != made:
                raise ConfigError(
                    f"{out} holds the gap of other runs or settings: pass --replace to replace it, or "
                    "--out another directory"
                )
    except ConfigError as error:
        sys.exit(f"error: {error}")
    torch.set_num_threads(cfg.threads)
    rows = gap_rows(amortized, groups, settings)
    out.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(rows)
    table.drop(columns=["specialist_returns", "disc_amortized_each"]).to_csv(out / GAP_CSV, index=False)
    rundir.write_json(
        {**made, "goals": {"return_gap": RETURN_GOAL, "ratio": RATIO_GOAL}, "points": rows}, out / GAP_JSON
    )
    shown = ["point", "amortized_return", "specialist_return", "return_gap", "disc_amortized", "disc_seeds", "ratio"]
    print(table[shown].to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    print(json.dumps({"gap": str(out / GAP_CSV)}))


if __name__ == "__main__":
    main()
