"""``python -m cogmodel.baselines [overrides]``: mean returns of the reference players.

Plays ``episodes`` episodes with each of oracle, blind_stag, blind_plant and observer
(:data:`cogmodel.references.REFERENCE_PLAYERS`) at the composed config and writes into the run
directory ``baselines.json`` (mean return, its standard error, mean length and outcome rates
per player) and ``board.png`` (a rendered first board). The last line printed is one JSON
object ``{player: mean_return}``.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import matplotlib
import matplotlib.image
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from cogmodel import rundir
from cogmodel.baselines_check import check_baselines, check_out
from cogmodel.checked import once
from cogmodel.config import CogConfig, EnvConfig, parse
from cogmodel.device import resolve_device
from cogmodel.env.engine import StagHunt
from cogmodel.env.render import render_frames
from cogmodel.references import reference_summaries
from cogmodel.settings import PlayConfig


def checked(cfg: DictConfig, out: Path | None = None) -> tuple[EnvConfig, CogConfig, PlayConfig]:
    """The game and eye parameters and the play settings, after every key of the app is checked
    (cogmodel.baselines_check.check_baselines), and the run directory ``out``, where given."""
    play = check_baselines(cfg, out)
    return *parse(cfg), play


def run_baselines(cfg: DictConfig) -> dict[str, dict[str, float]]:
    """:func:`cogmodel.references.reference_summaries` at the app's ``cfg``."""
    env, cog, play = checked(cfg)
    return reference_summaries(env, cog, play.episodes, play.seed, play.num_envs)


@hydra.main(config_path="pkg://cogmodel.conf", config_name="baselines", version_base="1.3")
def main(cfg: DictConfig) -> float:
    out = Path(HydraConfig.get().runtime.output_dir)
    # Checked before Hydra wrote anything (cogmodel/callback.py): its settings taken, not checked again.
    play = once("baselines", cfg, lambda: check_baselines(cfg, out), lambda _: check_out(out))
    env, cog = parse(cfg)
    torch.set_num_threads(play.threads)
    device = resolve_device(play.device, "device")
    results = reference_summaries(env, cog, play.episodes, play.seed, play.num_envs, device)
    rundir.write_json(results, out / rundir.BASELINES)
    game = StagHunt(env, cog, num_envs=1)
    game.reset(play.seed)
    matplotlib.use("Agg")  # files only, whatever display the shell has
    matplotlib.image.imsave(out / rundir.BOARD, render_frames(game)[0])
    print(f"baselines at {out}")
    print(json.dumps({name: round(r["mean_return"], 4) for name, r in results.items()}))
    return results["oracle"]["mean_return"]


if __name__ == "__main__":
    main()
