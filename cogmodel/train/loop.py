"""PPO with an LSTM for agent B (the model, section 4), read top to bottom as CleanRL's loop.

Each update: :func:`collect` rolls out ``rollout_steps`` steps of ``num_envs`` games and
computes advantages that never bootstrap across an episode end; :func:`update` makes ``epochs``
passes over minibatches of whole episode segments, each run through the LSTM in one call
(cogmodel/train/segments.py); :func:`log_row` summarises the update in one row of
``metrics.parquet``. Everything carried from one update to the next is one
:class:`TrainState`, so a checkpoint is its ``state_dict`` (PureJaxRL's ``runner_state``).
:func:`train` is the whole run: :func:`begin` (a fresh state or the checkpoint's), then one
:func:`advance` per update, its rows going to :class:`RunLog`, with checkpoints between.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from cogmodel import rundir
from cogmodel.agent.load import initial_weights
from cogmodel.agent.model import Agent, State, choose, log_prob_and_entropy
from cogmodel.agent.player import AgentPlayer
from cogmodel.config import RunConfig, TrainConfig, parse_run
from cogmodel.device import on_device, resolve_device
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.episodes import play, summarise
from cogmodel.references import reference_summaries
from cogmodel.train.ppo import Loss, compute_gae, explained_variance, ppo_loss, scale_by_told, told_size
from cogmodel.train.scalars import Scalars
from cogmodel.train.segments import pack, segments

RECENT = 100  # episodes in the running mean return shown and logged as return_100
DERIVED = ("obs", "tiles")  # TrainState's fields a checkpoint leaves out: the restored game gives them
LOSSES = (*Loss._fields[1:], "grad_norm")  # metrics.parquet's loss columns: every part of the loss but the total


class DivergedError(RuntimeError):
    """Training produced a non-finite loss, gradient or weight. It is raised before that update
    writes anything, so the run directory keeps its last finite checkpoint to resume from."""


def _check_finite(update: int, name: str, value: torch.Tensor) -> None:
    if not bool(torch.isfinite(value).all()):
        raise DivergedError(
            f"update {update}: the {name} is not finite ({value.flatten()[:1].item()}); the run "
            "stops and keeps its last checkpoint (a smaller train.lr or train.max_grad_norm may help)"
        )


@dataclass
class TrainState:
    """Everything a run carries from one update to the next; a checkpoint is its :meth:`state_dict`."""

    agent: Agent
    optimizer: torch.optim.Optimizer
    generator: torch.Generator  # action sampling and minibatch order
    game: StagHunt
    obs: dict[str, torch.Tensor]  # the games' current observation (restored with the game)
    tiles: torch.Tensor  # the encoder's input of ``obs`` (restored from it): the next rollout's first, cut once
    state: State  # the LSTM's memory of every game
    first: torch.Tensor  # (B,) bool: the game's episode starts at this step
    episode_return: torch.Tensor  # (B,) return so far of each game's episode
    recent: deque  # the last RECENT episodes' returns
    update: int  # updates done
    env_steps: int  # steps done, all games together
    wall_s: float  # seconds spent in updates and evaluations
    metrics: list[dict]  # metrics.parquet's rows so far
    evals: list[dict]  # eval.parquet's rows so far

    @classmethod
    def start(cls, run: RunConfig, device: torch.device | str = "cpu") -> TrainState:
        """A fresh run's state on ``device``: the network seeded with ``run.seed``, the games
        reset to theirs. The weights are drawn on the CPU and then moved, so a seed starts every
        device from the same network."""
        device = torch.device(device)
        torch.manual_seed(run.seed)  # the network's initial weights
        agent = Agent(run.env, run.cog, run.agent, run.prior).to(device)
        n = run.train.num_envs
        game = StagHunt(run.env, run.cog, n, final_obs=False, prior=run.prior, observe=agent.observes, device=device)
        obs = game.reset(run.seed * n)
        # fused: one kernel for all the weights, about a third of the per-tensor loop's time here
        optimizer = torch.optim.Adam(agent.parameters(), lr=run.train.lr, eps=1e-5, fused=True)
        return cls(
            agent=agent,
            optimizer=optimizer,
            generator=torch.Generator(device).manual_seed(run.seed),
            game=game,
            obs=obs,
            tiles=agent.observe(obs),
            state=agent.initial_state(n),
            first=torch.ones(n, dtype=torch.bool, device=device),
            episode_return=torch.zeros(n, device=device),
            recent=deque(maxlen=RECENT),
            update=0,
            env_steps=0,
            wall_s=0.0,
            metrics=[],
            evals=[],
        )

    def state_dict(self) -> dict:
        """One entry per field (but ``obs`` and ``tiles``, which the game's own state restores)."""
        return {f.name: _saved(getattr(self, f.name)) for f in fields(self) if f.name not in DERIVED}

    def load_state_dict(self, saved: dict) -> None:
        """Go on from :meth:`state_dict`'s ``saved``, exactly as the saved run would have."""
        for f in fields(self):
            if f.name in DERIVED:
                continue
            value, entry = getattr(self, f.name), saved[f.name]
            if isinstance(value, torch.Generator):
                value.set_state(entry)
            elif isinstance(value, StagHunt):
                self.obs = value.load_state_dict(entry)
            elif isinstance(value, deque):
                setattr(self, f.name, deque(entry, maxlen=value.maxlen))
            elif isinstance(value, torch.Tensor):  # the memory and returns: the checkpoint holds CPU copies
                setattr(self, f.name, entry.to(value.device))
            elif isinstance(value, tuple):  # the LSTM's memory (h, c)
                setattr(self, f.name, tuple(x.to(v.device) for x, v in zip(entry, value)))
            elif hasattr(value, "load_state_dict"):
                value.load_state_dict(entry)
            else:
                setattr(self, f.name, entry)
        self.tiles = self.agent.observe(self.obs)


def _saved(value):
    if isinstance(value, torch.Generator):
        return value.get_state()
    if isinstance(value, deque):
        return list(value)
    return value.state_dict() if hasattr(value, "state_dict") else value


@dataclass
class Rollout:
    """One update's T steps of B games: (T, B, ...) records, and what the log row reports of them."""

    tiles: torch.Tensor  # (T, B, tiles, values) the encoder's input
    location: torch.Tensor  # (T, B, 2) where each glimpse was cut
    condition: torch.Tensor | None  # (T, B, told) what an amortized agent is told (Agent.conditions), else None
    first: torch.Tensor  # (T, B) bool: an episode starts at the step
    move: torch.Tensor  # (T, B) long
    gaze: torch.Tensor  # (T, B) long
    label: torch.Tensor  # (T, B) long: A's drawn policy, the intent head's target
    log_prob: torch.Tensor  # (T, B) of the actions taken, when taken
    value: torch.Tensor  # (T, B)
    intent_hit: torch.Tensor  # (T, B) bool: the intent head's most probable policy was A's
    advantages: torch.Tensor  # (T, B) GAE, never bootstrapped across an episode end
    returns: torch.Tensor  # (T, B) advantages + values
    initial_state: State  # the memory before the first step, for the update's unrolls
    ended: dict[str, list]  # return, length and outcome of each episode that ended
    saccades: int  # steps that moved the eyes
    amplitude_deg: float  # their amplitudes summed


def collect(ts: TrainState, tc: TrainConfig) -> Rollout:
    """Play ``rollout_steps`` steps of every game with the current network, no gradients; the
    buffers are made on the games' device."""
    with on_device(ts.game.device):
        return _collect(ts, tc)


def _collect(ts: TrainState, tc: TrainConfig) -> Rollout:
    T, B = tc.rollout_steps, tc.num_envs
    agent, game = ts.agent, ts.game
    tiles_buf, location_buf = torch.zeros(T, B, *agent.tile_shape), torch.zeros(T, B, 2)
    condition_buf = None if agent.condition is None else torch.zeros(T, B, agent.condition.in_features)
    first_buf, done_buf, hit_buf = (torch.zeros(T, B, dtype=torch.bool) for _ in range(3))
    move_buf, gaze_buf, label_buf = (torch.zeros(T, B, dtype=torch.long) for _ in range(3))
    log_prob_buf, value_buf, reward_buf = torch.zeros(T, B), torch.zeros(T, B), torch.zeros(T, B)
    initial_state, ended, saccades, amplitude_deg = ts.state, {"return": [], "length": [], "outcome": []}, 0, 0.0
    with torch.no_grad():
        for t in range(T):
            tiles_buf[t], location_buf[t], first_buf[t] = ts.tiles, ts.obs["location"], ts.first
            label_buf[t] = game.partner_policy
            condition = agent.conditions(ts.obs)  # this episode's draws: the reset that began it made them
            if condition is not None:
                condition_buf[t] = condition
            heads, ts.state = agent.step(ts.tiles, ts.obs["location"], ts.state, ts.first, condition)
            actions = choose(heads, ts.generator)
            prev_gaze = game.prev_gaze
            ts.obs, reward, done, info = game.step(actions.move, actions.gaze)
            ts.tiles = agent.observe(ts.obs)
            move_buf[t], gaze_buf[t], log_prob_buf[t] = actions.move, actions.gaze, actions.log_prob
            value_buf[t], reward_buf[t], done_buf[t] = heads.value, reward, done
            hit_buf[t] = heads.intent.argmax(-1) == label_buf[t]
            moved_eyes = actions.gaze != prev_gaze
            saccades += int(moved_eyes.sum())
            amplitude_deg += float(info["saccade_amplitude_deg"][moved_eyes].sum())
            ts.episode_return += reward
            if done.any():
                ended["return"] += ts.episode_return[done].tolist()
                ended["length"] += info["step"][done].tolist()
                ended["outcome"] += info["outcome"][done].tolist()
                ts.episode_return = ts.episode_return.masked_fill(done, 0.0)
            ts.first = done
        next_value = agent.step(ts.tiles, ts.obs["location"], ts.state, ts.first, agent.conditions(ts.obs))[0].value
        advantages, returns = compute_gae(reward_buf, value_buf, done_buf, next_value, tc.gamma, tc.gae_lambda)
    ts.env_steps += T * B
    ts.recent.extend(ended["return"])
    return Rollout(
        tiles_buf,
        location_buf,
        condition_buf,
        first_buf,
        move_buf,
        gaze_buf,
        label_buf,
        log_prob_buf,
        value_buf,
        hit_buf,
        advantages,
        returns,
        initial_state,
        ended,
        saccades,
        amplitude_deg,
    )


def update(ts: TrainState, ro: Rollout, tc: TrainConfig, gaze_ent_coef: float, told: bool = False) -> dict[str, float]:
    """``epochs`` x ``minibatches`` PPO steps over whole episode segments; the mean of each of :data:`LOSSES`.
    With ``told`` (``agent.told``) each step's advantages are divided by their size at its told
    values, and its gaze entropy weighted by that size (cogmodel/train/ppo.py). ``gaze_ent_coef``
    is the gaze entropy bonus's weight at this update (:func:`schedule`)."""
    with on_device(ts.game.device):
        return _update(ts, ro, tc, gaze_ent_coef, told)


def _update(ts: TrainState, ro: Rollout, tc: TrainConfig, gaze_ent_coef: float, told: bool) -> dict[str, float]:
    T, B = ro.move.shape
    seg = segments(ro.first)
    flat = lambda x: x.reshape(T * B, *x.shape[2:])  # noqa: E731  (index t * B + b)
    tiles, location, move, gaze = flat(ro.tiles), flat(ro.location), flat(ro.move), flat(ro.gaze)
    condition = None if ro.condition is None else flat(ro.condition)
    old_log_prob, old_value, label = flat(ro.log_prob), flat(ro.value), flat(ro.label)
    advantages, returns = flat(ro.advantages), flat(ro.returns)
    ent_weight = None
    if told:  # config checks that the agent is told something
        ent_weight = torch.ones(T * B, 2)
        ent_weight[:, 1] = told_size(advantages, condition).float()  # the raw advantages' size at the told values
        advantages = scale_by_told(advantages, condition)
    losses = []
    for _ in range(tc.epochs):
        order = torch.randperm(len(seg.game), generator=ts.generator)
        for chosen in order.tensor_split(tc.minibatches):
            mb = pack(seg, chosen, B)
            fresh, game_of = seg.fresh[mb.segments, None], seg.game[mb.segments]
            start = ts.agent.initial_state(len(game_of))  # an episode's first memory
            h0 = torch.where(fresh, start[0], ro.initial_state[0][game_of])
            c0 = torch.where(fresh, start[1], ro.initial_state[1][game_of])
            heads = ts.agent.unroll(
                tiles[mb.index],
                location[mb.index],
                mb.batch_sizes,
                (h0, c0),
                None if condition is None else condition[mb.index],
            )
            log_prob, entropy = log_prob_and_entropy(heads, move[mb.index], gaze[mb.index])
            loss = ppo_loss(
                log_prob,
                old_log_prob[mb.index],
                advantages[mb.index],
                heads.value,
                old_value[mb.index],
                returns[mb.index],
                entropy,
                heads.intent,
                label[mb.index],
                clip=tc.clip,
                clip_value_loss=tc.clip_value_loss,
                ent_coef=(tc.ent_coef, gaze_ent_coef),
                vf_coef=tc.vf_coef,
                intent_coef=tc.intent_coef,
                norm_adv=tc.norm_adv,
                ent_weight=None if ent_weight is None else ent_weight[mb.index],
            )
            _check_finite(ts.update, "loss", loss.total.detach())
            ts.optimizer.zero_grad()
            loss.total.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(ts.agent.parameters(), tc.max_grad_norm)
            _check_finite(ts.update, "gradient norm", grad_norm)
            ts.optimizer.step()
            losses.append(torch.stack([*(x.detach() for x in loss[1:]), grad_norm]))
    for name, weight in ts.agent.named_parameters():  # finite gradients can still step to inf
        _check_finite(ts.update, f"weight {name}", weight.detach())
    return dict(zip(LOSSES, torch.stack(losses).mean(0).tolist()))


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def log_row(
    ts: TrainState, ro: Rollout, losses: dict[str, float], lr: float, gaze_ent_coef: float, elapsed_s: float
) -> dict:
    """The update's row of ``metrics.parquet``."""
    steps = ro.move.numel()
    outcomes = np.asarray(ro.ended["outcome"])
    return {
        "update": ts.update,
        "env_steps": ts.env_steps,
        "wall_s": ts.wall_s + elapsed_s,
        "sps": steps / elapsed_s,
        "episodes": len(ro.ended["return"]),
        "episodic_return": _mean(ro.ended["return"]),
        "return_100": _mean(ts.recent),
        "episode_length": _mean(ro.ended["length"]),
        **{f"rate_{name}": _mean(outcomes == code) for code, name in enumerate(OUTCOMES) if code},
        **losses,
        "explained_variance": explained_variance(ro.value.reshape(-1), ro.returns.reshape(-1)),
        "intent_accuracy": float(ro.intent_hit.float().mean()),
        "saccade_rate": ro.saccades / steps,
        "saccade_amplitude_deg": ro.amplitude_deg / ro.saccades if ro.saccades else math.nan,
        "learning_rate": lr,
        "gaze_ent_coef": gaze_ent_coef,
    }


def evaluation_rows(agent: Agent, run: RunConfig, update: int, env_steps: int) -> list[dict]:
    """Greedy and sampled play of ``eval_episodes`` episodes on the fixed evaluation games, at
    the run's ``cog`` values and mix even where training draws them from a prior: the point
    that references.json's players are measured at (on the network's device)."""
    tc = run.train
    device = agent.move.weight.device
    n = min(tc.num_envs, tc.eval_episodes)
    game = StagHunt(run.env, run.cog, n, final_obs=False, observe=agent.observes, device=device)
    rows = []
    for mode in ("greedy", "sampled"):
        generator = torch.Generator(device).manual_seed(tc.eval_seed)
        player = AgentPlayer(agent, greedy=mode == "greedy", generator=generator)
        rows.append(
            {
                "update": update,
                "env_steps": env_steps,
                "policy": mode,  # eval.parquet's name for the mode
                **summarise(play(game, player, tc.eval_episodes, tc.eval_seed)),
            }
        )
    return rows


class RunLog:
    """Where a run's rows go: ``metrics.parquet`` and ``eval.parquet`` (the state's lists, written
    at each checkpoint), TensorBoard and the progress bar."""

    def __init__(self, ts: TrainState, tc: TrainConfig, run_dir: Path):
        self.ts, self.tc, self.run_dir = ts, tc, run_dir
        self.scalars = Scalars(
            run_dir, ts.env_steps, enabled=tc.tensorboard
        )  # TensorBoard, from where this run goes on
        self.bar = tqdm(
            total=tc.num_updates * tc.batch_steps,
            initial=ts.env_steps,
            unit="step",
            disable=not tc.progress,
            dynamic_ncols=True,
        )

    def metrics(self, row: dict) -> None:
        self.ts.metrics.append(row)
        self.scalars.update(row)
        self.bar.update(self.tc.batch_steps)
        self.bar.set_postfix(sps=f"{row['sps']:.0f}", return_100=f"{row['return_100']:.2f}")

    def evaluation(self, rows: list[dict]) -> None:
        self.ts.evals += rows
        self.scalars.evaluation(rows)

    def write(self) -> None:
        rundir.write_table(self.ts.metrics, self.run_dir / rundir.METRICS)
        rundir.write_table(self.ts.evals, self.run_dir / rundir.EVAL)
        self.scalars.flush()  # TensorBoard's files then hold at least what the tables hold

    def close(self) -> None:
        self.bar.close()
        self.scalars.close()


def begin(cfg: DictConfig, run: RunConfig, run_dir: Path) -> tuple[TrainState, dict]:
    """The state to train from, in a prepared ``run_dir``: a fresh run's (its references.json
    written), or its last checkpoint's with ``train.resume``; and the plain config that the
    run directory and the model keep."""
    tc = run.train
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    device = resolve_device(tc.device, "train.device")  # before prepare writes anything
    checkpoint = rundir.prepare(run_dir, plain, tc.resume)
    torch.set_num_threads(tc.threads)
    ts = TrainState.start(run, device)
    if checkpoint is None:
        rundir.write_json(
            reference_summaries(run.env, run.cog, tc.eval_episodes, tc.eval_seed, tc.num_envs),
            run_dir / rundir.REFERENCES,
        )
        if tc.init is not None:  # fine-tuning: the network starts as train.init's ended; Adam starts afresh
            ts.agent.load_state_dict(initial_weights(run))  # CPU tensors, copied onto the network's device
    else:
        ts.load_state_dict(checkpoint)
    return ts, plain


def schedule(tc: TrainConfig, update: int) -> tuple[float, float]:
    """The step size and the gaze entropy bonus's weight at ``update`` (1 to ``num_updates``):
    each falls linearly from its configured value at the first update to 0 after the last where
    ``anneal_lr`` and ``anneal_gaze_ent`` say so, and is constant otherwise."""
    left = 1.0 - (update - 1) / tc.num_updates
    return (
        tc.lr * left if tc.anneal_lr else tc.lr,
        tc.gaze_ent_coef * left if tc.anneal_gaze_ent else tc.gaze_ent_coef,
    )


def advance(ts: TrainState, run: RunConfig, log: RunLog) -> bool:
    """One update: the step size of its schedule, a rollout, PPO on it, its log row, and the
    evaluation due after it (every ``eval_every`` updates and at the last); whether it evaluated."""
    tc = run.train
    ts.update += 1
    started = time.perf_counter()
    lr, gaze_ent_coef = schedule(tc, ts.update)
    for group in ts.optimizer.param_groups:
        group["lr"] = lr
    rollout = collect(ts, tc)
    losses = update(ts, rollout, tc, gaze_ent_coef, run.agent.told)
    log.metrics(log_row(ts, rollout, losses, lr, gaze_ent_coef, time.perf_counter() - started))
    evaluated = ts.update % tc.eval_every == 0 or ts.update == tc.num_updates
    if evaluated:
        log.evaluation(evaluation_rows(ts.agent, run, ts.update, ts.env_steps))
    ts.wall_s += time.perf_counter() - started
    return evaluated


def train(cfg: DictConfig, run_dir: Path, on_eval: Callable[[Agent, int, int], None] | None = None) -> dict:
    """Train agent B at the composed ``cfg`` (conf/train.yaml) into ``run_dir``; returns the
    summary also written to ``summary.json``. Every config error is raised before any work.

    With a ``prior`` section (``prior=default``, conf/prior/) every training game draws its own
    cognitive parameters at each reset. With ``agent.conditioned`` (``experiment=amortized``) the
    agent is told them and learns a policy for each point of the prior; without it, one policy
    for the whole prior.

    ``on_eval(agent, update, env_steps)`` is called after each evaluation (a fit reports its
    discrepancy there; an exception it raises, such as a pruned trial, ends the run after the
    metrics and evaluations so far are written).

    With ``train.resume``, a run that finished at this config returns its saved summary and
    writes nothing (rundir.finished); a killed one goes on from its last checkpoint."""
    run = parse_run(cfg)
    tc = run.train
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    done = rundir.finished(run_dir, plain, tc.resume)
    if done is not None:  # resumed after it finished (a sweep finished in place): left as it is
        return done
    resolve_device(tc.device, "train.device")  # refused before the directory is made
    with rundir.writing(run_dir):  # one process at a time writes a run directory
        ts, plain = begin(cfg, run, run_dir)
        log = RunLog(ts, tc, run_dir)
        while ts.update < tc.num_updates:
            evaluated = advance(ts, run, log)
            if evaluated and on_eval is not None:
                try:
                    on_eval(ts.agent, ts.update, ts.env_steps)
                except BaseException:
                    log.write()
                    log.close()
                    raise
            if ts.update % tc.checkpoint_every == 0 or ts.update == tc.num_updates:
                log.write()
                rundir.save(ts.state_dict(), run_dir / rundir.CHECKPOINT)
        log.close()
        rundir.save({"agent": ts.agent.state_dict(), "config": plain}, run_dir / rundir.MODEL)
        return _summary(ts, tc, run_dir)


def _summary(ts: TrainState, tc: TrainConfig, run_dir: Path) -> dict:
    """The final figures, written to ``summary.json``: the sweeper's ``eval_return`` among them."""
    final = {e["policy"]: e for e in ts.evals if e["update"] == ts.update}
    summary = {
        "updates": ts.update,
        "env_steps": ts.env_steps,
        "wall_s": ts.wall_s,
        "sps": ts.env_steps / ts.wall_s,
        "return_100": ts.metrics[-1]["return_100"],
        "eval_return": final["sampled"]["mean_return"],
        "eval_greedy_return": final["greedy"]["mean_return"],
        "eval_episodes": tc.eval_episodes,
    }
    rundir.write_json(summary, run_dir / rundir.SUMMARY)
    return summary
