"""Configs saved by earlier versions, read at the values they ran at: the keys added since."""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf

# Keys added to a section after run directories were first written, each with the value every
# run written before it ran at: a saved config (a run's, a play session's) that lacks one is read
# with that value (:func:`backfill`), so that runs of an earlier version still load, evaluate
# and resume. A composed config must still hold every key.
ADDED_KEYS: dict[str, Any] = {
    "train.anneal_gaze_ent": False,
    "cog.acuity": "pyramid",
    "cog.half_res_deg": 2.3,
    "train.init": None,
    "train.device": "cpu",
    # Every one of A's policies a key of the mix: a saved mix that does not name one ran without it.
    "env.partner_mix.switcher": None,
    "env.partner_mix.hesitant": None,
    "env.partner_mix.follower": None,
    "env.partner_mix.noisy": None,
}


def backfill(cfg: DictConfig) -> DictConfig:
    """A saved config ``cfg`` with each of :data:`ADDED_KEYS` that its section lacks set to the
    value runs ran at before the key existed (sections it does not hold stay absent)."""
    for dotted, value in ADDED_KEYS.items():
        section, leaf = dotted.rsplit(".", 1)
        node = OmegaConf.select(cfg, section)
        if isinstance(node, DictConfig) and leaf not in node:
            node[leaf] = value
    return cfg
