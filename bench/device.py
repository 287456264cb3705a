"""``python -m bench.device``: training steps/s on the accelerator against the CPU, by batch size.

Our trainer (cogmodel/train/loop.py) at the default config (conf/train.yaml) but for
``train.num_envs``, on ``train.device=cpu`` and, where torch sees a CUDA device, on
``train.device=cuda``: at 256, 1,024 and 4,096 games by default. Each figure is the median over
interleaved repeats of per-update steps/s (rollout plus update, the first update of each run
left out as its warm-up; no evaluation); ``ratio_cuda_vs_cpu`` holds the accelerator's figure
over the CPU's at each size. On a machine without CUDA the accelerator part is skipped with a
message, its figures are absent, ``accelerator`` is null, and the CPU part runs anyway.

The evaluation episodes are cut to ``--eval-episodes`` (the run's last update still evaluates,
outside the measured rows), so that the whole check fits one call of a few minutes.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import cogmodel  # noqa: F401  (first, so OpenMP's wait policy is set before torch loads)

# isort: split
import torch
from hydra import compose, initialize_config_dir

from bench.report import write
from bench.train import ours_sps
from cogmodel.config import CONF_DIR

SIZES = (256, 1024, 4096)  # train.num_envs


def sps(device: str, num_envs: int, updates: int, eval_episodes: int, overrides: list[str]) -> list[float]:
    """Per-update steps/s of one training run of ``updates`` updates on ``device``, warm-up left out."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="train",
            overrides=[
                "train.progress=false",
                "train.tensorboard=false",
                f"train.device={device}",
                f"train.num_envs={num_envs}",
                f"train.eval_episodes={eval_episodes}",
                *overrides,
            ],
        )
    return ours_sps(cfg, updates)[1:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/device.json"))
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="train.num_envs values")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--updates", type=int, default=3, help="updates per run (the first is the warm-up)")
    parser.add_argument("--eval-episodes", type=int, default=16, help="train.eval_episodes of each run")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/train.yaml")
    args = parser.parse_args()
    if args.updates < 2:
        parser.error("--updates must be at least 2: the first update of each run is its warm-up")
    accelerator = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    devices = ["cpu"] + (["cuda"] * (accelerator is not None))
    if accelerator is None:
        print(
            "bench.device: torch sees no CUDA device (torch.cuda.is_available() is False): the "
            "accelerator part is skipped, the CPU part runs",
            file=sys.stderr,
        )
    runs: dict[str, list[float]] = {f"{d}_{n}": [] for n in args.sizes for d in devices}
    for _ in range(args.repeats):  # interleaved, so drift in machine load hits every case alike
        for n in args.sizes:
            for d in devices:
                runs[f"{d}_{n}"] += sps(d, n, args.updates, args.eval_episodes, args.overrides)
    median = {k: statistics.median(v) for k, v in runs.items()}
    ratios = {str(n): median[f"cuda_{n}"] / median[f"cpu_{n}"] for n in args.sizes} if accelerator else {}
    largest = str(max(args.sizes))
    write(
        args.out,
        median,
        runs,
        f"ratio_cuda_vs_cpu_at_{largest}",
        ratios.get(largest),
        ratio_cuda_vs_cpu=ratios,
        accelerator=accelerator,
        config={
            "sizes": args.sizes,
            "updates": args.updates,
            "repeats": args.repeats,
            "eval_episodes": args.eval_episodes,
            "overrides": args.overrides,
        },
        cuda=torch.version.cuda,
    )


if __name__ == "__main__":
    main()
