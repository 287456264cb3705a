"""``python -m cogmodel.baselines [overrides]``: mean returns of the reference policies.

Plays ``episodes`` episodes with each of oracle, blind_stag, blind_plant and observer
(:data:`cogmodel.policies.REFERENCE`) at the composed config and writes into the run directory
``baselines.json`` (mean return, its standard error, mean length and outcome rates per policy)
and ``board.png`` (a rendered first board). The last line printed is one JSON object
``{policy: mean_return}``.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import matplotlib
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from cogmodel.config import CogConfig, EnvConfig, _int, parse
from cogmodel.env.engine import StagHunt
from cogmodel.env.render import render_frames
from cogmodel.policies import REFERENCE, reference_policy
from cogmodel.rollout import play, summarise

RESULTS = "baselines.json"


def _checked(cfg: DictConfig) -> tuple[EnvConfig, CogConfig]:
    """The game and eye parameters, after every key of the app is checked."""
    env, cog = parse(cfg)
    for key in ("episodes", "num_envs", "threads"):
        _int(cfg, "", key, 1)
    return env, cog


def reference_summaries(env: EnvConfig, cog: CogConfig, episodes: int, seed: int,
                        num_envs: int) -> dict[str, dict[str, float]]:
    """Each reference policy's summary (see :func:`cogmodel.rollout.summarise`) over
    ``episodes`` episodes of games seeded ``seed + i``."""
    game = StagHunt(env, cog, min(num_envs, episodes))
    return {name: summarise(play(game, reference_policy(name), episodes, seed)) for name in REFERENCE}


def run_baselines(cfg: DictConfig, checked: tuple[EnvConfig, CogConfig] | None = None) -> dict[str, dict[str, float]]:
    """:func:`reference_summaries` at the baselines app's ``cfg``."""
    env, cog = checked or _checked(cfg)
    return reference_summaries(env, cog, cfg.episodes, cfg.seed, cfg.num_envs)


@hydra.main(config_path="../conf", config_name="baselines", version_base="1.3")
def main(cfg: DictConfig) -> float:
    out = Path(HydraConfig.get().runtime.output_dir)
    if (out / RESULTS).exists():
        raise FileExistsError(f"{out / RESULTS} already holds results; choose another hydra.run.dir")
    env, cog = _checked(cfg)  # every config error before any game starts
    torch.set_num_threads(cfg.threads)
    results = run_baselines(cfg, (env, cog))
    (out / RESULTS).write_text(json.dumps(results, indent=2))
    game = StagHunt(env, cog, num_envs=1)
    game.reset(cfg.seed)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(out / "board.png", render_frames(game)[0])
    print(f"baselines at {out}")
    print(json.dumps({name: round(r["mean_return"], 4) for name, r in results.items()}))
    return results["oracle"]["mean_return"]


if __name__ == "__main__":
    main()
