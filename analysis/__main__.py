"""``python -m analysis [RUN_OR_SWEEP_DIR ...] --out figures``: every figure for a set of runs.

Runs not yet evaluated are evaluated first (conf/evaluate.yaml's settings; ``--episodes``
overrides the count); runs evaluated before keep their evaluation, whatever its settings. Figures go to ``--out`` as PNG and PDF, and the tables behind them as
CSV, so a reader can check any number drawn.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch
from omegaconf import OmegaConf

from analysis import figures
from analysis.film import film_gif, film_strip, replay
from analysis.load import find_runs, load, run_table
from cogmodel.config import CONF_DIR
from cogmodel.evaluate.__main__ import SETTINGS, evaluate, settings_of
from cogmodel.train import rundir

NO_RUNS = ("no training runs under {roots}. Train one with `make run` (trains, evaluates, draws) or "
           "`python -m cogmodel.train`, then run `make figures RUNS=<dir>`.")


def draw_all(roots: list[str], out: Path, episodes: int | None = None) -> list[Path]:
    """Evaluate what needs it, then draw every figure for the runs under ``roots`` into ``out``."""
    runs = find_runs(roots)
    if not runs:
        raise SystemExit(NO_RUNS.format(roots=", ".join(roots)))
    cfg = OmegaConf.load(CONF_DIR / "evaluate.yaml")
    cfg.run = roots[0]
    if episodes is not None:
        cfg.episodes = episodes
    settings = settings_of(cfg)
    torch.set_num_threads(cfg.threads)
    evaluate([r for r in runs if (r / rundir.MODEL).is_file() and not (r / SETTINGS).is_file()], settings)
    table = run_table(runs)
    metrics, steps, episodes_ = load(roots, "metrics"), load(roots, "steps"), load(roots, "episodes")
    written: list[Path] = []
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "runs.csv", index=False)
    written += figures.save(figures.learning_curves(metrics, table), out, "learning_curves")
    if len(steps):
        written += figures.save(figures.figure2_entropy(steps), out, "figure2_entropy")
        written += figures.save(figures.figure2_mix(steps), out, "figure2_mix")
        first = table.iloc[0]
        w_deg = first["env.deg_per_image"] * min(1.0, first["env.width"] / first["env.height"])
        h_deg = first["env.deg_per_image"] * min(1.0, first["env.height"] / first["env.width"])
        written += figures.save(figures.gaze_heatmap(steps, w_deg, h_deg, (first["env.height"], first["env.width"])),
                                out, "gaze_heatmap")
        params = figures.swept(table) or [None]
        for p in params:
            name = "outcomes" if p is None else f"outcomes_by_{p.replace('.', '_')}"
            written += figures.save(figures.outcomes_by_parameter(episodes_, p), out, name)
        summary = episodes_.groupby("run")[["return", "length", "saccades"]].mean()
        summary.to_csv(out / "episodes_by_run.csv")
        trained = [r for r in runs if (r / rundir.MODEL).is_file()]
        frames = replay(trained[0], seed=settings["seed"], greedy=settings["policy"] == "greedy")
        written += figures.save(film_strip(frames), out, "film_strip")
        written.append(film_gif(frames, out / "film.gif"))
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="*", default=["runs"], help="run or sweep directories (default: runs)")
    parser.add_argument("--out", type=Path, default=Path("figures"))
    parser.add_argument("--episodes", type=int, default=None, help="evaluation episodes per run (default: conf)")
    args = parser.parse_args(argv)
    missing = [r for r in args.roots if not Path(r).exists()]
    if missing:
        sys.exit(NO_RUNS.format(roots=", ".join(missing)))
    written = draw_all(args.roots, args.out, args.episodes)
    print(json.dumps({"figures": [str(p) for p in written]}))


if __name__ == "__main__":
    main()
