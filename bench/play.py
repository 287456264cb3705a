"""``python -m bench.play``: the play server's step latency with 20 sessions at once.

Starts ``python -m cogmodel.play`` on a free loopback port (every step logged and fsynced, as in
a study) and plays, over loopback with httpx, first one scripted session alone (the baseline),
then 20 at once, 50 steps each (:func:`cogmodel.play.client.play_session`): paced like people
(a think time of 150-350 ms before each key press) and unpaced (each client sends its next step
as soon as the last is answered, a stress far beyond any lab). The JSON holds the p50 and p95
step latency (ms, request sent to answer read) of each, the paced p95 over the lone session's,
and every latency. The goal on 2 cores: p95 at most 50 ms with 20 sessions.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import tempfile
from pathlib import Path

from cogmodel.play.client import async_client, play_session, serving

SESSIONS, STEPS = 20, 50
# A person's time between key presses here: 150-350 ms (20 such people make 80 steps/s).
THINK_MS = (150.0, 350.0)


def percentile(values: list[float], q: float) -> float:
    return statistics.quantiles(values, n=100, method="inclusive")[q - 1]


async def crowd(url: str, sessions: int, prefix: str, think_ms: tuple[float, float] = (0.0, 0.0)) -> list[float]:
    async with async_client() as client:
        runs = await asyncio.gather(
            *(play_session(client, url, f"{prefix}{i:02d}", STEPS, i, think_ms) for i in range(sessions))
        )
    return [ms for _, latencies in runs for ms in latencies]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/play.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        overrides = [f"play.root={tmp}/play", "play.practice=0", "play.episodes=10", "play.port=0"]
        with serving(overrides, Path(tmp)) as (url, _):
            runs = {
                "alone": asyncio.run(crowd(url, 1, "alone")),
                "paced": asyncio.run(crowd(url, SESSIONS, "paced", THINK_MS)),
                "unpaced": asyncio.run(crowd(url, SESSIONS, "unpaced")),
            }
    figures = {"sessions": SESSIONS, "steps_per_session": STEPS, "think_ms": THINK_MS}
    for name, latencies in runs.items():
        figures[f"{name}_p50_ms"] = percentile(latencies, 50)
        figures[f"{name}_p95_ms"] = percentile(latencies, 95)
    figures["paced_p95_over_alone"] = figures["paced_p95_ms"] / figures["alone_p95_ms"]
    print(json.dumps(figures, indent=2))
    args.out.write_text(json.dumps({**figures, **{f"{k}_ms": v for k, v in runs.items()}}, indent=2))


if __name__ == "__main__":
    main()
