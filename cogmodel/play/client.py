"""Driving the play server from Python: start it as its own process, and play scripted sessions.

:func:`serving` runs ``python -m cogmodel.play`` with overrides and yields its URL; scripted
participants (:func:`play_session`) then play through the same API as the page, so a lab can
check its server (``make bench-play`` measures step latency with 20 at once) before people come.
"""

from __future__ import annotations

import asyncio
import os
import random
import signal
import socket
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


# Browsers send a request at once; without TCP_NODELAY httpx's header and body writes would wait
# out the server's delayed ACK (Nagle), and the latency measured would be the kernel's.
NODELAY = [(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)]


def async_client(timeout_s: float = 60.0) -> httpx.AsyncClient:
    """An httpx client that sends like a browser (:data:`NODELAY`)."""
    return httpx.AsyncClient(transport=httpx.AsyncHTTPTransport(socket_options=NODELAY), timeout=timeout_s)


def sync_client(url: str, timeout_s: float = 60.0) -> httpx.Client:
    """The same, blocking, with ``url`` as its base."""
    return httpx.Client(base_url=url, transport=httpx.HTTPTransport(socket_options=NODELAY), timeout=timeout_s)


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
    client: httpx.AsyncClient,
    url: str,
    participant: str,
    steps: int,
    seed: int,
    think_ms: tuple[float, float] = (0.0, 0.0),
) -> tuple[dict[str, Any], list[float]]:
    """Play ``steps`` steps of a new session of ``participant`` (episodes started as they end;
    the session's ``play.practice + play.episodes`` must hold them), waiting a think time drawn
    uniformly from ``think_ms`` before each key press (a person's pace; (0, 0): as fast as the
    server answers), and return (the session's last state with its secret, each step's latency
    in ms)."""
    rng = random.Random(seed)
    created = (await client.post(f"{url}/api/sessions", json={"participant": participant})).raise_for_status().json()
    base, secret = f"{url}/api/sessions/{participant}/{created['session']}", created["secret"]
    latencies, episode, step, done, state = [], -1, 0, True, created
    for _ in range(steps):
        if done:
            episode += 1
            (await client.post(f"{base}/episodes", json={"secret": secret, "episode": episode})).raise_for_status()
            step, done = 0, False
        if think_ms[1] > 0:
            await asyncio.sleep(rng.uniform(*think_ms) / 1000)
        t0 = time.perf_counter()
        response = await client.post(f"{base}/steps", json=step_body(secret, episode, step, rng))
        latencies.append(1000 * (time.perf_counter() - t0))
        out = response.raise_for_status().json()
        step, done = out["step"], out["done"]
        state = out.get("state", state)
    return {**state, "secret": secret}, latencies
