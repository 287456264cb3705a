"""``python -m analysis [RUN_OR_SWEEP_DIR ...] --out figures``: every figure for a set of runs.

Runs not yet evaluated are evaluated first (conf/evaluate.yaml's settings; ``--episodes``
overrides the count); runs evaluated before keep their evaluation, whatever its settings. Figures go to ``--out`` as PNG and PDF, and the tables behind them as
CSV, so a reader can check any number drawn.

Person sessions under the directories (cogmodel/evaluate/people.py: ``session.json`` beside
``eval_steps.parquet``) are drawn beside the agents: Figure 2 against the ideal observer's
entropy, the gaze heat-map and the film strip, labelled by participant.

The film strip replays episodes of one trained run (``--film-run``, default the first): by
default the first evaluation board on which A follows each policy of the run's mix;
``--film-policy`` names the policies, ``--film-episode`` gives boards by index. Bad film
options stop the app before any evaluation or drawing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from analysis import NO_RUNS


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "roots", nargs="*", default=["runs"], help="run, sweep or play-session directories (default: runs)"
    )
    parser.add_argument("--out", type=Path, default=Path("figures"))
    parser.add_argument("--episodes", type=int, default=None, help="evaluation episodes per run (default: conf)")
    parser.add_argument(
        "--film-policy",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="film the first evaluation board on which A follows each POLICY (default: every "
        "policy of positive probability in the film run's env.partner_mix, unless "
        "--film-episode is given)",
    )
    parser.add_argument(
        "--film-episode",
        nargs="+",
        type=int,
        default=[],
        metavar="N",
        help="film evaluation board N, the first episode of the game seeded seed + N",
    )
    parser.add_argument(
        "--film-run", type=Path, default=None, metavar="DIR", help="the trained run to film (default: the first found)"
    )
    args = parser.parse_args(argv)
    missing = [r for r in args.roots if not Path(r).exists()]
    if missing:  # refused before the figures' libraries load (seconds of imports)
        sys.exit(NO_RUNS.format(roots=", ".join(missing)))
    import matplotlib

    matplotlib.use("Agg")  # files only, whatever display the shell has
    from analysis.draw import draw_all

    written = draw_all(args.roots, args.out, args.episodes, args.film_policy, args.film_episode, args.film_run)
    print(json.dumps({"figures": [str(p) for p in written]}))


if __name__ == "__main__":
    main()
