"""``python -m cogmodel.train [overrides]``: train agent B into a run directory (conf/train.yaml).

The last line printed is one JSON object, the run's summary. The app returns the final
evaluation return of the sampled policy, the figure a Hydra sweeper optimises. With
``prior=default`` (conf/prior/) each training game draws its own cognitive parameters at every
reset, and with ``experiment=amortized`` the agent is told them (``agent.conditioned``).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from cogmodel.train.loop import train


@hydra.main(config_path="pkg://cogmodel.conf", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> float:
    out = Path(HydraConfig.get().runtime.output_dir)
    summary = train(cfg, out)
    print(f"trained into {out}")
    print(json.dumps(summary))
    return summary["eval_return"]


if __name__ == "__main__":
    main()
