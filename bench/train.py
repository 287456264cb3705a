"""``python -m bench.train``: end-to-end training steps/s, ours against a CleanRL-style loop and SB3.

Both train the same network (cogmodel/agent/model.py) on the same game at the default config
(conf/train.yaml), with the same PPO loss, batch, epochs and minibatches, on the same torch
thread count (``train.threads``). They differ only where CleanRL's ``ppo_atari_lstm.py``
differs from our trainer:

- ours: the batched engine, and the update runs each minibatch's episode segments through the
  LSTM in one call (cogmodel/train/loop.py);
- reference: ``gymnasium.vector.SyncVectorEnv`` over single ``cogmodel/StagHunt-v0`` envs,
  numpy observations converted every step, and the update re-runs the LSTM one time step at a
  time with the memory masked at episode starts (CleanRL's ``get_states``), minibatches made of
  whole env columns. It does not track A's policy, so its intent targets are a constant: the
  same arithmetic, another label.

A general library on the same game: sb3-contrib's ``RecurrentPPO`` at its defaults
(``MultiInputLstmPolicy``: the glimpse flattened into two 256-unit LSTMs, actor and critic;
128 steps per env per rollout, 10 epochs of 128-step minibatches) over ``make_vec_env``'s 8
Monitor-wrapped single envs, on the same torch thread count; its figure is steps/s per
iteration (rollout plus update), from one rollout start to the next.

Contention (issue: a researcher's machine is never idle): ours is also timed beside one busy
process (``while True: pass``) and beside a second default training (the train app in a process
of its own, whose logged steps/s are read back); ``kept_*`` are those figures over ours alone.

Each figure is the median over interleaved repeats of per-update steps/s (rollout plus
update, no evaluation); the JSON holds every repeat.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import cogmodel  # noqa: F401  (registers the env; first, so OpenMP's wait policy is set before torch loads)

# isort: split
import gymnasium as gym
import numpy as np
import pandas as pd
import torch
from hydra import compose, initialize_config_dir

from bench.report import write
from cogmodel.agent.model import Agent, choose, log_prob_and_entropy
from cogmodel.config import parse_run
from cogmodel.rundir import read_table
from cogmodel.schema import CONF_DIR
from cogmodel.train.loop import train
from cogmodel.train.ppo import ppo_loss


def ours_sps(cfg, updates: int) -> list[float]:
    tc = parse_run(cfg).train
    cfg.train.total_steps = updates * tc.batch_steps
    cfg.train.eval_every = updates + 1  # only the final evaluation, outside the measured rows
    with tempfile.TemporaryDirectory() as tmp:
        train(cfg, Path(tmp) / "run")
        return pd.read_parquet(Path(tmp) / "run" / "metrics.parquet").sps.tolist()


ROOT = Path(__file__).resolve().parent.parent
BUSY = [sys.executable, "-c", "while True: pass"]  # one process that keeps one core busy


@contextmanager
def competing(cmd: list[str], ready: Path | None = None):
    """Run ``cmd`` beside the block; with ``ready``, wait until that file exists (the competitor
    is past its set-up). The competitor is killed when the block ends."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while ready is not None and not ready.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"competitor {cmd} did not start training (exit {proc.poll()})")
            time.sleep(0.2)
        time.sleep(1.0)  # both of its threads are busy by now
        yield proc
    finally:
        proc.kill()
        proc.wait()


def logged_sps(run: Path) -> list[float]:
    """Steps/s per update that a running training has logged (it replaces the file each update)."""
    return read_table(run / "metrics.parquet").sps.tolist()


def side_by_side_sps(cfg, updates: int, overrides: list[str]) -> tuple[list[float], list[float]]:
    """Ours while a second default training (the train app, a process of its own) runs beside it:
    per-update steps/s of each, the competitor's from the updates it logged meanwhile."""
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "other"
        cmd = [
            sys.executable,
            "-m",
            "cogmodel.train",
            f"hydra.run.dir={other}",
            "train.progress=false",
            "train.total_steps=1000000000",
            "train.checkpoint_every=1",
            "train.eval_every=1000000",
            "train.tensorboard=false",
            *overrides,
        ]
        with competing(cmd, ready=other / "metrics.parquet"):
            before = len(logged_sps(other))
            ours = ours_sps(cfg, updates)
            # At least one of its updates ran while ours did: wait for it to be logged.
            deadline = time.monotonic() + 300
            while len(theirs := logged_sps(other)[before:]) == 0:
                if time.monotonic() > deadline:
                    raise RuntimeError("the competing training logged no update while ours ran")
                time.sleep(0.2)
    return ours, theirs


def reference_sps(cfg, updates: int) -> list[float]:
    """CleanRL's ppo_atari_lstm loop, on our game and network."""
    run = parse_run(cfg)
    tc = run.train
    torch.set_num_threads(tc.threads)
    torch.manual_seed(run.seed)
    N, T = tc.num_envs, tc.rollout_steps
    game_cfg = {"env": cfg.env, "cog": cfg.cog}
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make("cogmodel/StagHunt-v0", config=game_cfg) for _ in range(N)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    agent = Agent(run.env, run.cog, run.agent)
    optimizer = torch.optim.Adam(agent.parameters(), lr=tc.lr, eps=1e-5)
    gen = torch.Generator().manual_seed(run.seed)
    glimpse_shape = envs.single_observation_space["glimpse"].shape
    obs_g, obs_l = torch.zeros(T, N, *glimpse_shape), torch.zeros(T, N, 2)
    actions, logprobs = torch.zeros(T, N, 2, dtype=torch.long), torch.zeros(T, N)
    rewards, dones, values = torch.zeros(T, N), torch.zeros(T, N), torch.zeros(T, N)
    next_obs, _ = envs.reset(seed=run.seed * N)
    next_done = torch.ones(N)
    state = agent.initial_state(N)
    sps = []
    for _ in range(updates):
        start = time.perf_counter()
        initial_state = (state[0].clone(), state[1].clone())
        for step in range(T):
            obs_g[step], obs_l[step] = torch.from_numpy(next_obs["glimpse"]), torch.from_numpy(next_obs["location"])
            dones[step] = next_done
            with torch.no_grad():
                heads, state = agent.step(agent.tiles(obs_g[step], obs_l[step]), obs_l[step], state, next_done.bool())
                a = choose(heads, gen)
            actions[step, :, 0], actions[step, :, 1], logprobs[step], values[step] = (
                a.move,
                a.gaze,
                a.log_prob,
                heads.value,
            )
            next_obs, reward, term, trunc, _ = envs.step(np.stack([a.move.numpy(), a.gaze.numpy()], 1))
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            next_done = torch.as_tensor(np.logical_or(term, trunc), dtype=torch.float32)
        with torch.no_grad():  # CleanRL's GAE: dones mark observations that start an episode
            location = torch.from_numpy(next_obs["location"])
            heads, _ = agent.step(
                agent.tiles(torch.from_numpy(next_obs["glimpse"]), location), location, state, next_done.bool()
            )
            advantages, last = torch.zeros(T, N), 0
            for t in reversed(range(T)):
                nonterminal = 1.0 - (next_done if t == T - 1 else dones[t + 1])
                next_value = heads.value if t == T - 1 else values[t + 1]
                delta = rewards[t] + tc.gamma * next_value * nonterminal - values[t]
                advantages[t] = last = delta + tc.gamma * tc.gae_lambda * nonterminal * last
            returns = advantages + values
        envs_per_mb = N // tc.minibatches
        for _ in range(tc.epochs):
            perm = torch.randperm(N, generator=gen)
            for i in range(0, N, envs_per_mb):
                cols = perm[i : i + envs_per_mb]
                s = (initial_state[0][cols], initial_state[1][cols])
                outs = []
                for t in range(T):  # CleanRL's get_states: one LSTM step at a time, masked at starts
                    heads, s = agent.step(
                        agent.tiles(obs_g[t, cols], obs_l[t, cols]), obs_l[t, cols], s, dones[t, cols].bool()
                    )
                    outs.append(heads)
                cat = type(heads)(*(torch.cat([getattr(h, f) for h in outs]) for f in heads._fields))
                idx = (slice(None), cols)
                lp, ent = log_prob_and_entropy(cat, actions[idx][..., 0].reshape(-1), actions[idx][..., 1].reshape(-1))
                loss = ppo_loss(
                    lp,
                    logprobs[idx].reshape(-1),
                    advantages[idx].reshape(-1),
                    cat.value,
                    values[idx].reshape(-1),
                    returns[idx].reshape(-1),
                    ent,
                    cat.intent,
                    torch.zeros(len(lp), dtype=torch.long),
                    clip=tc.clip,
                    clip_value_loss=tc.clip_value_loss,
                    ent_coef=(tc.ent_coef, tc.gaze_ent_coef),
                    vf_coef=tc.vf_coef,
                    intent_coef=tc.intent_coef,
                    norm_adv=tc.norm_adv,
                )
                optimizer.zero_grad()
                loss.total.backward()
                torch.nn.utils.clip_grad_norm_(agent.parameters(), tc.max_grad_norm)
                optimizer.step()
        sps.append(T * N / (time.perf_counter() - start))
    envs.close()
    return sps


SB3_ENVS = 8  # make_vec_env's envs for RecurrentPPO (its default is 1; the example used 8)


def sb3_sps(cfg, updates: int) -> list[float]:
    """sb3-contrib's RecurrentPPO at its defaults on ``cogmodel/StagHunt-v0``: per-iteration steps/s."""
    from sb3_contrib import RecurrentPPO  # the bench extra; imported only by this case
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    run = parse_run(cfg)
    torch.set_num_threads(run.train.threads)
    envs = make_vec_env(
        "cogmodel/StagHunt-v0", n_envs=SB3_ENVS, seed=run.seed, env_kwargs={"config": {"env": cfg.env, "cog": cfg.cog}}
    )
    model = RecurrentPPO("MultiInputLstmPolicy", envs, seed=run.seed, device="cpu")
    starts: list[float] = []

    class RolloutClock(BaseCallback):
        def _on_rollout_start(self) -> None:
            starts.append(time.perf_counter())

        def _on_step(self) -> bool:
            return True

    batch = model.n_steps * envs.num_envs
    model.learn(total_timesteps=updates * batch, callback=RolloutClock())
    starts.append(time.perf_counter())  # the last iteration's update has ended
    envs.close()
    return [batch / (b - a) for a, b in zip(starts, starts[1:])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/train.json"))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--updates", type=int, default=8, help="updates of ours per repeat")
    parser.add_argument("--reference-updates", type=int, default=1, help="updates of the reference per repeat")
    parser.add_argument(
        "--sb3-updates", type=int, default=1, help="iterations of RecurrentPPO per repeat (0: no SB3 row)"
    )
    parser.add_argument(
        "--no-contention",
        dest="contention",
        action="store_false",
        help="skip the cases with a busy process and with a second training beside ours",
    )
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/train.yaml")
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["train.progress=false", *args.overrides])
    runs: dict[str, list[float]] = {
        "ours": [],
        "cleanrl_reference": [],
        "sb3_recurrent_ppo": [],
        "ours_one_busy_process": [],
        "ours_side_by_side": [],
        "other_side_by_side": [],
    }
    for _ in range(args.repeats):  # interleaved, so drift in machine load hits every case alike
        runs["ours"] += ours_sps(cfg.copy(), args.updates)[1:]  # the first update warms up
        runs["cleanrl_reference"] += reference_sps(cfg.copy(), args.reference_updates)
        if args.sb3_updates:
            runs["sb3_recurrent_ppo"] += sb3_sps(cfg.copy(), args.sb3_updates)
        if args.contention:
            with competing(BUSY):
                runs["ours_one_busy_process"] += ours_sps(cfg.copy(), args.updates)[1:]
            ours, theirs = side_by_side_sps(cfg.copy(), args.updates, args.overrides)
            runs["ours_side_by_side"] += ours[1:]
            runs["other_side_by_side"] += theirs
    runs = {k: v for k, v in runs.items() if v}
    median = {k: statistics.median(v) for k, v in runs.items()}
    tc = parse_run(cfg).train
    kept = {}
    if args.contention:  # shares of the alone figure kept under contention
        kept = {
            "kept_with_one_busy_process": median["ours_one_busy_process"] / median["ours"],
            "kept_side_by_side": min(median["ours_side_by_side"], median["other_side_by_side"]) / median["ours"],
        }
    write(
        args.out,
        median,
        runs,
        "ratio_ours_vs_reference",
        median["ours"] / median["cleanrl_reference"],
        **({"ratio_ours_vs_sb3": median["ours"] / median["sb3_recurrent_ppo"]} if args.sb3_updates else {}),
        **kept,
        config={
            "num_envs": tc.num_envs,
            "rollout_steps": tc.rollout_steps,
            "threads": tc.threads,
            "overrides": args.overrides,
        },
    )


if __name__ == "__main__":
    main()
