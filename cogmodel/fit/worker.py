"""A fit's trial loop: one worker's share of an Optuna study over a run's config.

Every trial trains agent B at one point of the search space (``cog.*``, ``train.*`` and
``agent.*`` keys; Hydra's compose API builds the config), reports its objective on a short
evaluation after each of the training's evaluations, and is pruned when it reports badly. The
objective (``fit.objective``) is either the discrepancy (cogmodel/infer/summaries.py) to target
behaviour, minimised (fitting cognitive parameters), or the sampled policy's mean return,
maximised (tuning the training recipe). The study lives in an Optuna storage
(cogmodel/fit/storage.py), so any number of worker processes, on one machine (the default
journal file) or several (an RDB URL), can run it together by name.
"""

from __future__ import annotations

from pathlib import Path

import optuna
import torch
from omegaconf import DictConfig

from cogmodel import rundir
from cogmodel.agent.load import load_agent
from cogmodel.agent.model import Agent
from cogmodel.config import parse_run
from cogmodel.fit.bootstrap import STATS, stats_attr
from cogmodel.fit.recipe import mean_return
from cogmodel.fit.report import moments_path
from cogmodel.fit.space import Compose, at_point
from cogmodel.fit.spec import FitSpec, trial_config
from cogmodel.fit.storage import FINISHED, open_study, run_number, trial_due, worker_id
from cogmodel.fit.target import ensure_target, model_records
from cogmodel.infer.summaries import discrepancy, moments, statistics
from cogmodel.infer.target import read_target
from cogmodel.train.loop import train


class Surplus(Exception):
    """A trial asked for when the trials before it already make ``n_trials``."""


def run_worker(spec: FitSpec, fit_dir: Path, compose: Compose) -> optuna.Study:
    """Run trials until the study holds ``n_trials`` finished ones (complete or pruned), all
    workers together, with Optuna's ``Study.optimize`` (which keeps an RDB trial's heartbeat).

    A worker whose next trial would be one too many waits while other workers' trials run, and
    takes up the retry of any whose worker dies (:func:`trial_due`), so a survivor finishes
    the study alone. A trial asked for when the trials before it (running, waiting or finished)
    already make ``n_trials`` (two workers asked at once) is told FAIL at once with user
    attribute ``surplus``. A retry trains in its series' first run directory
    (:func:`run_number`) from the latest checkpoint there.

    Each report is the objective of one ``eval_episodes``-episode evaluation of the sampled
    policy on the fit's boards: its discrepancy to the target, or its mean return (reward per
    episode)."""
    study, storage = open_study(spec, fit_dir)  # a study of the other direction is refused before any training
    if spec.objective == "discrepancy":
        target_steps, target_episodes = read_target(ensure_target(spec, fit_dir, compose), report=print)
        target = statistics(target_steps, target_episodes, spec.curve_steps)
    active = FINISHED + (optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)
    if spec.amortized:
        amortized, agent_cfg = load_agent(spec.agent)
        torch.set_num_threads(parse_run(agent_cfg).train.threads)

    def objective(trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", worker_id())  # first, so the journal's reaper knows the trial's owner
        trials = study.get_trials(deepcopy=False)
        if sum(t.number < trial.number and t.state in active for t in trials) >= spec.n_trials:
            trial.set_user_attr("surplus", True)
            raise Surplus(f"trial {trial.number}: the trials before it already make fit.n_trials = {spec.n_trials}")
        params = {k: d.suggest(trial, k) for k, d in spec.space.items()}
        last_stats: list[dict] = []

        def measure(agent: Agent, cfg: DictConfig) -> float:
            steps, episodes = model_records(agent, cfg, spec, spec.eval_episodes)
            if spec.objective == "return":
                return mean_return(episodes)
            stats = statistics(steps, episodes, spec.curve_steps)
            last_stats[:] = [stats_attr(stats)]  # the final report's, for the bootstrap
            if spec.bootstrap["model"]:  # the last report's episodes, for the bootstrap to redraw
                moments(steps, episodes, spec.curve_steps).save(moments_path(fit_dir, trial.number))
            return discrepancy(stats, target)

        if spec.amortized:  # evaluate the amortized agent at the point: no training, no reports
            value = measure(amortized, trial_config(spec, params))
            trial.set_user_attr(STATS, last_stats[0])
            print(f"trial {trial.number} {params}: {spec.objective} {value:.3f}", flush=True)
            return value
        cfg = compose(at_point(spec.overrides, params))
        total_steps = parse_run(cfg).train.total_steps
        reported: list[float] = []

        def on_eval(agent: Agent, update: int, env_steps: int) -> None:
            value = measure(agent, cfg)
            reported.append(value)
            trial.report(value, env_steps)
            if trial.should_prune():
                print(
                    f"trial {trial.number} {params}: pruned, {spec.objective} {value:.3f} at {env_steps} steps",
                    flush=True,
                )
                raise optuna.TrialPruned(f"{spec.objective} {value:.3f} at {env_steps} steps")

        run_dir = fit_dir / "trials" / f"{run_number(next(t for t in trials if t.number == trial.number)):04d}"
        cfg.train.resume = (run_dir / rundir.CHECKPOINT).is_file()
        if not (run_dir / rundir.SUMMARY).is_file():
            train(cfg, run_dir, on_eval)
        if not reported:
            # Trained to its end before its worker was killed (while writing model.pt, or after):
            # the final evaluation is that of the saved model.
            on_eval(load_agent(run_dir)[0], -1, total_steps)
        if last_stats:
            trial.set_user_attr(STATS, last_stats[0])
        print(f"trial {trial.number} {params}: {spec.objective} {reported[-1]:.3f}", flush=True)
        return reported[-1]

    def next_or_stop(study: optuna.Study, _: optuna.trial.FrozenTrial) -> None:
        if not trial_due(study, storage, spec):
            study.stop()

    if trial_due(study, storage, spec):
        study.optimize(objective, callbacks=[next_or_stop], catch=(Surplus,))
    return study
