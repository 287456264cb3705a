"""The JSON every benchmark writes: median steps/s, the ratio it is about, every repeat, the machine."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import torch


def write(
    out: Path, median: dict[str, float], runs: dict[str, list[float]], ratio_key: str, ratio: float | None, **extra
) -> dict:
    """Write the figures to ``out`` and print their rounded summary as one JSON line (a ratio of
    None: a case that did not run here, written as null)."""
    result = {
        "steps_per_s": median,
        ratio_key: ratio,
        "repeats": runs,
        **extra,
        "torch": torch.__version__,
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(
        json.dumps(
            {
                "steps_per_s": {k: round(v) for k, v in median.items()},
                ratio_key: None if ratio is None else round(ratio, 1),
            }
        )
    )
    return result


def timed(spent: dict[str, float], phase: str, fn):
    """``fn`` adding the seconds each call takes to ``spent[phase]`` (the phase timers of
    bench.env and bench.phases)."""

    def call(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[phase] += time.perf_counter() - start

    return call
