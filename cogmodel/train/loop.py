"""PPO with an LSTM for agent B (SPEC section 4), read top to bottom as CleanRL's loop.

Each update: roll out ``rollout_steps`` steps of ``num_envs`` games; compute advantages that
never bootstrap across an episode end; then ``epochs`` passes over minibatches of whole
episode segments, each run through the LSTM in one call (cogmodel/train/segments.py).
"""

from __future__ import annotations

import math
import time
from collections import deque
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from cogmodel import rundir
from cogmodel.agent.model import Agent, choose, log_prob_and_entropy
from cogmodel.agent.player import AgentPlayer
from cogmodel.config import RunConfig, parse_run
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.episodes import play, summarise
from cogmodel.references import reference_summaries
from cogmodel.train.ppo import compute_gae, explained_variance, ppo_loss
from cogmodel.train.scalars import Scalars
from cogmodel.train.segments import pack, segments

RECENT = 100  # episodes in the running mean return shown and logged as return_100


def evaluate(agent: Agent, run: RunConfig, update: int, env_steps: int) -> list[dict]:
    """Greedy and sampled play of ``eval_episodes`` episodes on the fixed evaluation games."""
    tc = run.train
    game = StagHunt(run.env, run.cog, min(tc.num_envs, tc.eval_episodes), final_obs=False)
    rows = []
    for mode in ("greedy", "sampled"):
        policy = AgentPlayer(agent, greedy=mode == "greedy",
                             generator=torch.Generator().manual_seed(tc.eval_seed))
        rows.append({"update": update, "env_steps": env_steps, "policy": mode,
                     **summarise(play(game, policy, tc.eval_episodes, tc.eval_seed))})
    return rows


def train(cfg: DictConfig, run_dir: Path, on_eval: Callable[[Agent, int, int], None] | None = None) -> dict:
    """Train agent B at the composed ``cfg`` (conf/train.yaml) into ``run_dir``; returns the
    summary also written to ``summary.json``. Every config error is raised before any work.

    ``on_eval(agent, update, env_steps)`` is called after each evaluation (a fit reports its
    discrepancy there; an exception it raises, such as a pruned trial, ends the run after the
    metrics and evaluations so far are written)."""
    run = parse_run(cfg)
    tc = run.train
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    checkpoint = rundir.prepare(run_dir, plain, tc.resume)
    torch.set_num_threads(tc.threads)
    torch.manual_seed(run.seed)  # the network's initial weights
    agent = Agent(run.env, run.cog, run.agent)
    optimizer = torch.optim.Adam(agent.parameters(), lr=tc.lr, eps=1e-5)
    generator = torch.Generator().manual_seed(run.seed)  # action sampling and minibatch order
    game = StagHunt(run.env, run.cog, tc.num_envs, final_obs=False)
    T, B = tc.rollout_steps, tc.num_envs

    if checkpoint is None:
        rundir.write_json(reference_summaries(run.env, run.cog, tc.eval_episodes, tc.eval_seed, tc.num_envs),
                          run_dir / rundir.REFERENCES)
        obs = game.reset(run.seed * B)
        state, first = agent.initial_state(B), torch.ones(B, dtype=torch.bool)
        update, env_steps, wall_s, metrics, evals = 0, 0, 0.0, [], []
        episode_return, recent = torch.zeros(B), deque(maxlen=RECENT)
    else:
        agent.load_state_dict(checkpoint["agent"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        generator.set_state(checkpoint["generator"])
        obs = game.load_state_dict(checkpoint["game"])
        state, first = checkpoint["state"], checkpoint["first"]
        update, env_steps, wall_s = checkpoint["update"], checkpoint["env_steps"], checkpoint["wall_s"]
        metrics, evals = checkpoint["metrics"], checkpoint["evals"]
        episode_return, recent = checkpoint["episode_return"], deque(checkpoint["recent"], maxlen=RECENT)
    scalars = Scalars(run_dir, env_steps, enabled=tc.tensorboard)  # TensorBoard, from where this run goes on

    def write_logs(metrics: list[dict], evals: list[dict]) -> None:
        rundir.write_table(metrics, run_dir / rundir.METRICS)
        rundir.write_table(evals, run_dir / rundir.EVAL)
        scalars.flush()  # TensorBoard's files then hold at least what the tables hold

    n_tiles, tile_values = agent.observe(game, obs).shape[1:]
    tiles_buf = torch.zeros(T, B, n_tiles, tile_values)
    location_buf = torch.zeros(T, B, 2)
    first_buf = torch.zeros(T, B, dtype=torch.bool)
    move_buf, gaze_buf, label_buf = (torch.zeros(T, B, dtype=torch.long) for _ in range(3))
    log_prob_buf, value_buf, reward_buf = torch.zeros(T, B), torch.zeros(T, B), torch.zeros(T, B)
    done_buf, intent_hit_buf = torch.zeros(T, B, dtype=torch.bool), torch.zeros(T, B, dtype=torch.bool)
    bar = tqdm(total=tc.num_updates * tc.batch_steps, initial=env_steps, unit="step", disable=not tc.progress,
               dynamic_ncols=True)

    while update < tc.num_updates:
        update += 1
        started = time.perf_counter()
        lr = tc.lr * (1.0 - (update - 1) / tc.num_updates) if tc.anneal_lr else tc.lr
        for group in optimizer.param_groups:
            group["lr"] = lr
        initial_state = state
        ended = {"return": [], "length": [], "outcome": []}
        saccades, amplitude_deg = 0, 0.0

        # ---- rollout: T steps of B games, no gradients ----
        with torch.no_grad():
            for t in range(T):
                tiles = agent.observe(game, obs)
                tiles_buf[t], location_buf[t], first_buf[t] = tiles, obs["location"], first
                label_buf[t] = game.partner_policy  # A's drawn policy: the intent head's target
                heads, state = agent.step(tiles, obs["location"], state, first)
                actions = choose(heads, generator)
                prev_gaze = game.prev_gaze
                obs, reward, done, info = game.step(actions.move, actions.gaze)
                move_buf[t], gaze_buf[t], log_prob_buf[t] = actions.move, actions.gaze, actions.log_prob
                value_buf[t], reward_buf[t], done_buf[t] = heads.value, reward, done
                intent_hit_buf[t] = heads.intent.argmax(-1) == label_buf[t]
                moved_eyes = actions.gaze != prev_gaze
                saccades += int(moved_eyes.sum())
                amplitude_deg += float(info["saccade_amplitude_deg"][moved_eyes].sum())
                episode_return += reward
                if done.any():
                    ended["return"] += episode_return[done].tolist()
                    ended["length"] += info["step"][done].tolist()
                    ended["outcome"] += info["outcome"][done].tolist()
                    episode_return = episode_return.masked_fill(done, 0.0)
                first = done
            next_value = agent.step(agent.observe(game, obs), obs["location"], state, first)[0].value
            advantages, returns = compute_gae(reward_buf, value_buf, done_buf, next_value, tc.gamma, tc.gae_lambda)
        env_steps += T * B
        recent.extend(ended["return"])

        # ---- learning: epochs x minibatches of whole episode segments ----
        seg = segments(first_buf)
        flat = lambda x: x.reshape(T * B, *x.shape[2:])  # noqa: E731  (index t * B + b)
        b_tiles, b_location, b_move, b_gaze = flat(tiles_buf), flat(location_buf), flat(move_buf), flat(gaze_buf)
        b_log_prob, b_value, b_label = flat(log_prob_buf), flat(value_buf), flat(label_buf)
        b_advantages, b_returns = flat(advantages), flat(returns)
        losses = []
        for epoch in range(tc.epochs):
            order = torch.randperm(len(seg.game), generator=generator)
            for chosen in order.tensor_split(tc.minibatches):
                mb = pack(seg, chosen, B)
                fresh, game_of = seg.fresh[mb.segments, None], seg.game[mb.segments]
                h0 = torch.where(fresh, 0.0, initial_state[0][game_of])
                c0 = torch.where(fresh, 0.0, initial_state[1][game_of])
                heads = agent.unroll(b_tiles[mb.index], b_location[mb.index], mb.batch_sizes, (h0, c0))
                log_prob, entropy = log_prob_and_entropy(heads, b_move[mb.index], b_gaze[mb.index])
                loss = ppo_loss(log_prob, b_log_prob[mb.index], b_advantages[mb.index], heads.value,
                                b_value[mb.index], b_returns[mb.index], entropy, heads.intent, b_label[mb.index],
                                clip=tc.clip, clip_value_loss=tc.clip_value_loss,
                                ent_coef=(tc.ent_coef, tc.gaze_ent_coef),
                                vf_coef=tc.vf_coef, intent_coef=tc.intent_coef, norm_adv=tc.norm_adv)
                optimizer.zero_grad()
                loss.total.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(agent.parameters(), tc.max_grad_norm)
                optimizer.step()
                losses.append(torch.stack([*(x.detach() for x in loss[1:]), grad_norm]))

        # ---- logging ----
        elapsed = time.perf_counter() - started
        mean_loss = torch.stack(losses).mean(0).tolist()
        outcomes = np.asarray(ended["outcome"])
        row = {"update": update, "env_steps": env_steps, "wall_s": wall_s + elapsed, "sps": T * B / elapsed,
               "episodes": len(ended["return"]),
               "episodic_return": float(np.mean(ended["return"])) if ended["return"] else math.nan,
               "return_100": float(np.mean(recent)) if recent else math.nan,
               "episode_length": float(np.mean(ended["length"])) if ended["length"] else math.nan,
               **{f"rate_{name}": float((outcomes == code).mean()) if len(outcomes) else math.nan
                  for code, name in enumerate(OUTCOMES) if code},
               **dict(zip(("policy_loss", "value_loss", "entropy", "intent_loss", "approx_kl", "clip_fraction",
                           "grad_norm"),
                          mean_loss)),
               "explained_variance": explained_variance(b_value, b_returns),
               "intent_accuracy": float(intent_hit_buf.float().mean()),
               "saccade_rate": saccades / (T * B),
               "saccade_amplitude_deg": amplitude_deg / saccades if saccades else math.nan,
               "learning_rate": lr}
        metrics.append(row)
        scalars.update(row)
        bar.update(T * B)
        bar.set_postfix(sps=f"{row['sps']:.0f}", return_100=f"{row['return_100']:.2f}")
        last = update == tc.num_updates
        evaluated = update % tc.eval_every == 0 or last
        if evaluated:
            evaluation = evaluate(agent, run, update, env_steps)
            evals += evaluation
            scalars.evaluation(evaluation)
        wall_s += time.perf_counter() - started
        if evaluated and on_eval is not None:
            try:
                on_eval(agent, update, env_steps)
            except BaseException:
                write_logs(metrics, evals)
                scalars.close()
                raise
        if update % tc.checkpoint_every == 0 or last:
            write_logs(metrics, evals)
            rundir.save({"agent": agent.state_dict(), "optimizer": optimizer.state_dict(),
                         "generator": generator.get_state(), "game": game.state_dict(), "state": state,
                         "first": first, "update": update, "env_steps": env_steps, "wall_s": wall_s,
                         "metrics": metrics, "evals": evals, "episode_return": episode_return,
                         "recent": list(recent)}, run_dir / rundir.CHECKPOINT)
    bar.close()
    scalars.close()

    rundir.save({"agent": agent.state_dict(), "config": plain}, run_dir / rundir.MODEL)
    final = {e["policy"]: e for e in evals if e["update"] == update}
    summary = {"updates": update, "env_steps": env_steps, "wall_s": wall_s, "sps": env_steps / wall_s,
               "return_100": metrics[-1]["return_100"],
               "eval_return": final["sampled"]["mean_return"], "eval_greedy_return": final["greedy"]["mean_return"],
               "eval_episodes": tc.eval_episodes}
    rundir.write_json(summary, run_dir / rundir.SUMMARY)
    return summary
