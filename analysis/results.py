"""The Results and Decisions pages' figures, drawn from the committed evidence, ``docs/learning_runs.csv``.

One row of that table is one training run: its ``recipe`` (what it tested), its overrides and its
final figures (``eval_return``: the sampled policy's mean return over 1,000 evaluation episodes;
``sharp_corner_ratio``: an amortized agent's discrepancy at the sharp corner over its specialists'
seed-to-seed discrepancy). Each figure shows recipes as rows and seeds as points, so the spread
between seeds stays in view beside the difference between recipes.

    python -m analysis.results docs/learning_runs.csv --out docs/figures
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

# (figure name, title, x column, x label, [(panel title, [recipe, ...]), ...]); a recipe's rows at
# other budgets than the panel's first row are left out only where the panel names its budget.
FIGURES = [
    (
        "encoder",
        "The glimpse encoder",
        "eval_return",
        "final sampled return",
        [
            (
                "easy game (A always hunts), 400k steps",
                [
                    "easy game: retinotopic",
                    "easy game: retinotopic + LayerNorm",
                    "easy game: spatiotopic, remapped tile codes",
                    "easy game: spatiotopic, raw cell colours",
                    "easy game: spatiotopic, standardised colours",
                    "easy game: board in full view",
                ],
            ),
            (
                "default game, 1M steps (the LayerNorm row: 2M)",
                [
                    "default game, short: retinotopic",
                    "default game, short: retinotopic + LayerNorm",
                    "default game, short: spatiotopic",
                    "default game, short: board in full view",
                ],
            ),
        ],
    ),
    (
        "entropy",
        "The move head's entropy weight (default game, 5M and 17M steps)",
        "eval_return",
        "final sampled return",
        [
            ("5M steps", ["spatiotopic at move entropy 0.01", "default recipe"]),
            ("17M steps (experiment=paper)", ["paper budget at move entropy 0.01", "default recipe, paper budget"]),
        ],
    ),
    (
        "ablation",
        "Where the return comes from (default game, 5M steps)",
        "eval_return",
        "final sampled return",
        [
            (
                "move entropy 0.03 (the default recipe)",
                [
                    "ablation: perfect eyes",
                    "ablation: default",
                    "ablation: no intent loss",
                    "ablation: gaze pinned at the centre",
                    "ablation: board in full view",
                ],
            ),
            (
                "move entropy 0.01",
                [
                    "ablation at move entropy 0.01: perfect eyes",
                    "ablation at move entropy 0.01: default",
                    "ablation at move entropy 0.01: no intent loss",
                    "ablation at move entropy 0.01: gaze pinned at the centre",
                    "ablation at move entropy 0.01: board in full view",
                ],
            ),
        ],
    ),
    (
        "amortized",
        "The amortized agent at the sharp corner (20M steps unless named)",
        "sharp_corner_ratio",
        "discrepancy over the specialists' seed-to-seed discrepancy (goal 1.5)",
        [
            (
                "",
                [
                    "amortized, plain",
                    "amortized, edges and told advantages",
                    "amortized, edges, told advantages, gaze entropy halved",
                    "amortized, edges, told advantages, told gaze entropy",
                    "amortized, edges, told advantages, told gaze entropy, told heads",
                    "amortized recipe (experiment=amortized)",
                ],
            ),
        ],
    ),
]


def default_rows(runs: pd.DataFrame) -> pd.DataFrame:
    """The default recipe's seeds 0-2 stand as the ablation's default row, the same config."""
    rows = runs[runs.recipe == "default recipe"].copy()
    rows = rows[rows.overrides.str.contains(r"seed=[012]\b")]
    rows["recipe"] = "ablation: default"
    return rows


def strip(ax, runs: pd.DataFrame, recipes: list[str], x: str, goal: float | None = None) -> None:
    """One row per recipe, one point per run, the mean as a bar; the first recipe on top."""
    for i, recipe in enumerate(recipes):
        values = runs.loc[runs.recipe == recipe, x].dropna().astype(float)
        y = len(recipes) - 1 - i
        ax.scatter(values, [y] * len(values), color="C0", zorder=3, s=22)
        if len(values):
            ax.plot([values.mean()] * 2, [y - 0.3, y + 0.3], color="C3", lw=2)
            ax.annotate(
                f"n={len(values)}",
                (1.0, y),
                xycoords=("axes fraction", "data"),
                xytext=(4, -3),
                textcoords="offset points",
                fontsize=7,
                color="0.4",
            )
    ax.set_yticks(
        range(len(recipes)), [r.split(": ", 1)[-1].removeprefix("amortized, ") for r in reversed(recipes)], fontsize=8
    )
    if goal is not None:
        ax.axvline(goal, color="0.5", ls="--", lw=1)
    ax.grid(axis="x", alpha=0.3)


def draw(table: Path, out: Path) -> list[Path]:
    """Draw every figure of ``FIGURES`` from ``table`` into ``out`` as PNG; returns the files."""
    runs = pd.read_csv(table)
    runs = pd.concat([runs, default_rows(runs)], ignore_index=True)
    # Only the full-budget rows of a recipe: a stopped run or a shorter try is not a seed of it.
    full = runs.groupby("recipe").env_steps.transform("max")
    runs = runs[(runs.env_steps >= 0.6 * full) | runs.recipe.str.startswith("amortized")]
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, title, x, xlabel, panels in FIGURES:
        heights = [0.45 * len(recipes) + 0.9 for _, recipes in panels]
        fig, axes = plt.subplots(
            len(panels), 1, figsize=(7.5, sum(heights)), squeeze=False, gridspec_kw={"height_ratios": heights}
        )
        for ax, (panel, recipes) in zip(axes[:, 0], panels):
            strip(ax, runs, recipes, x, goal=1.5 if x == "sharp_corner_ratio" else None)
            ax.set_title(panel, fontsize=9, loc="left")
            ax.set_xlabel(xlabel, fontsize=8)
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m analysis.results", description=__doc__.splitlines()[0])
    parser.add_argument("table", type=Path, help="learning_runs.csv")
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args(argv)
    for path in draw(args.table, args.out):
        print(path)


if __name__ == "__main__":
    main()
