"""Driving the play server from Python: start it as its own process, and play scripted sessions.

:func:`serving` runs ``python -m cogmodel.play`` with overrides and yields its URL; scripted
participants (:func:`play_session`) then play through the same API as the page, so a lab can
check its server (``make bench-play`` measures step latency with 20 at once) before people come.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx


@contextmanager
def serving(overrides: list[str], cwd: Path, timeout_s: float = 120.0) -> Iterator[tuple[str, subprocess.Popen]]:
    """The play app started in ``cwd`` with Hydra ``overrides`` (``play.port=0`` picks a free
    port), as (URL without query, process); killed (SIGKILL) on leaving, if still running."""
    cmd = [sys.executable, "-m", "cogmodel.play", *overrides]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline, seen = time.monotonic() + timeout_s, []
        while True:
            line = proc.stdout.readline()
            if not line:
                raise RuntimeError(f"cogmodel.play exited ({proc.wait()}) before serving:\n{''.join(seen)}")
            seen.append(line)
            if "serving at " in line:
                url = line.split("serving at ", 1)[1].strip().split("?")[0].rstrip("/")
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"cogmodel.play did not serve within {timeout_s} s:\n{''.join(seen)}")
        yield url, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()


def step_body(secret: str, episode: int, step: int, rng: random.Random) -> dict[str, Any]:
    """A scripted participant's step: a random move, the gaze at a random point of the 4 x 4 deg
    image and a few pointer samples on the way there."""
    x, y = rng.uniform(-2, 2), rng.uniform(-2, 2)
    samples = [[16.7 * i, x * i / 4, y * i / 4] for i in range(1, 5)]
    return {
        "secret": secret,
        "episode": episode,
        "step": step,
        "move": rng.randrange(5),
        "gaze_deg": [x, y],
        "rt_ms": rng.uniform(100, 600),
        "pointer": samples,
    }


async def play_session(
    client: httpx.AsyncClient, url: str, participant: str, steps: int, seed: int
) -> tuple[dict[str, Any], list[float]]:
    """Play ``steps`` steps of a new session of ``participant`` (episodes started as they end;
    the session's ``play.practice + play.episodes`` must hold them) and return (the session's
    last state with its secret, each step's latency in ms)."""
    rng = random.Random(seed)
    created = (await client.post(f"{url}/api/sessions", json={"participant": participant})).raise_for_status().json()
    base, secret = f"{url}/api/sessions/{participant}/{created['session']}", created["secret"]
    latencies, episode, step, state = [], -1, 0, created
    for _ in range(steps):
        if episode < 0 or done:
            episode += 1
            (await client.post(f"{base}/episodes", json={"secret": secret, "episode": episode})).raise_for_status()
            step, done = 0, False
        t0 = time.perf_counter()
        response = await client.post(f"{base}/steps", json=step_body(secret, episode, step, rng))
        latencies.append(1000 * (time.perf_counter() - t0))
        out = response.raise_for_status().json()
        step, done = out["step"], out["done"]
        state = out.get("state", state)
    return {**state, "secret": secret}, latencies
