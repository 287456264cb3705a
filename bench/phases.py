"""``python -m bench.phases``: where one training update's time goes, at the default config.

Runs ``cogmodel.train.loop.train`` itself for ``--updates`` updates with a wall-clock timer
around each function below. A phase's figure is its median ms per update over the updates (the
first, warm-up, and those with an evaluation left out) and its share of the median update. Timers nest: "engine step" includes "glimpse"; "update forward" excludes
"backward". The evaluation (``evaluation_rows``, 1000 greedy + 1000 sampled episodes) is
timed apart, on the trained network, and reported per update at ``train.eval_every``'s rate.

- engine step: ``StagHunt.step`` (moves, rewards, respawns, the observation), of which
  glimpse: ``GlimpseSensor.from_cells`` (the pyramid cut from the cell types);
- remap: ``Agent.observe`` (the encoder's input: the spatiotopic remapping by default);
- rollout forward: ``Agent.step`` (encoder, LSTM, heads), and sampling: ``choose``;
- packing: ``segments`` and ``pack`` (episode segments into packed sequences);
- update forward: ``Agent.unroll``, ``log_prob_and_entropy`` and ``ppo_loss``;
- backward: ``Tensor.backward``; clip: ``clip_grad_norm_``; optimiser: ``Adam.step``;
- logging: ``log_row`` and the TensorBoard scalars; checkpoint: ``rundir.save``;
- other: the rest of the update (buffer writes, GAE, finiteness checks, bookkeeping).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections import defaultdict
from contextlib import ExitStack
from pathlib import Path
from unittest import mock

import cogmodel  # noqa: F401  (sets OpenMP's wait policy before torch loads)

# isort: split
import torch
from hydra import compose, initialize_config_dir

from bench.report import timed
from cogmodel import rundir
from cogmodel.agent.model import Agent
from cogmodel.config import parse_run
from cogmodel.env.engine import StagHunt
from cogmodel.schema import CONF_DIR
from cogmodel.train import loop
from cogmodel.train.scalars import Scalars
from cogmodel.vision.glimpse import GlimpseSensor

UPDATE = "update"
PHASES = [  # (owner, attribute, phase)
    (StagHunt, "step", "engine step"),
    (GlimpseSensor, "from_cells", "glimpse"),
    (Agent, "observe", "remap"),
    (Agent, "step", "rollout forward"),
    (loop, "choose", "sampling"),
    (loop, "segments", "packing"),
    (loop, "pack", "packing"),
    (Agent, "unroll", "update forward"),
    (loop, "log_prob_and_entropy", "update forward"),
    (loop, "ppo_loss", "update forward"),
    (torch.Tensor, "backward", "backward"),
    (torch.nn.utils, "clip_grad_norm_", "clip"),
    (torch.optim.Adam, "step", "optimiser"),
    (loop, "log_row", "logging"),
    (Scalars, "update", "logging"),
    (rundir, "save", "checkpoint"),
    (loop, "evaluation_rows", "evaluation"),
]


def profile(overrides: list[str], updates: int) -> dict:
    """{phase: {"ms": median ms per update, "share": of the median update}} (module docstring)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose("train", overrides=list(overrides))
    run = parse_run(cfg)
    tc = run.train
    cfg.train.total_steps = updates * tc.batch_steps
    cfg.train.progress = False
    spent: dict[str, float] = defaultdict(float)
    rows: list[dict[str, float]] = []
    started: list[float] = []
    collect = loop.collect

    def collect_timed(ts, tc_):  # an update runs from one collect to the next
        now = time.perf_counter()
        if started:
            rows.append({**spent, UPDATE: now - started[-1]})
        spent.clear()
        started.append(now)
        return collect(ts, tc_)

    with ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        for owner, name, phase in PHASES:
            stack.enter_context(mock.patch.object(owner, name, timed(spent, phase, getattr(owner, name))))
        stack.enter_context(mock.patch.object(loop, "collect", collect_timed))
        loop.train(cfg, Path(tmp) / "run")
    rows.append({**spent})  # the last update's evaluation (it never reached a next collect)
    # Updates with an evaluation count its engine steps and forwards too: they are left out of
    # the phases, and the evaluation is reported on its own.
    evaluation_s = statistics.mean(r["evaluation"] for r in rows if r.get("evaluation"))
    rows = [r for r in rows[1:] if not r.get("evaluation")]
    median = statistics.median(r[UPDATE] for r in rows)
    result = {}
    for phase in dict.fromkeys(p for _, _, p in PHASES[:-1]):
        ms = 1e3 * statistics.median(r.get(phase, 0.0) for r in rows)
        result[phase] = {"ms": round(ms, 2), "share": round(ms / (1e3 * median), 3)}
    other = median - sum(f["ms"] for p, f in result.items() if p != "glimpse") / 1e3  # glimpse: in the engine step
    result["other"] = {"ms": round(1e3 * other, 2), "share": round(other / median, 3)}
    per_update = evaluation_s / tc.eval_every  # one evaluation every eval_every updates
    result["evaluation"] = {
        "ms": round(1e3 * per_update, 2),
        "share": round(per_update / (median + per_update), 3),
        "each_s": round(evaluation_s, 2),
    }
    return {
        "phases": result,
        "update_ms": round(1e3 * median, 2),
        "steps_per_s": round(tc.batch_steps / median),
        "updates": len(rows),
        "threads": tc.threads,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overrides", nargs="*", help="config overrides, as for python -m cogmodel.train")
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--out", type=Path, default=Path("bench/phases.json"))
    args = parser.parse_args()
    result = profile(args.overrides, args.updates)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"{'phase':16s} {'ms/update':>10s} {'share':>6s}")
    for phase, figure in result["phases"].items():
        print(f"{phase:16s} {figure['ms']:10.1f} {figure['share']:6.1%}")
    print(f"{'update':16s} {result['update_ms']:10.1f}   {result['steps_per_s']} steps/s")


if __name__ == "__main__":
    main()
