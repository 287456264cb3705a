"""The play app's check (conf/play.yaml), run by the Hydra callback before Hydra writes anything
(cogmodel/callback.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cogmodel.config import parse
from cogmodel.memory import threads_of
from cogmodel.schema import bad, require_top
from cogmodel.settings import SessionConfig


def check_play_app(cfg: Any) -> SessionConfig:
    """conf/play.yaml: the game and eyes, the ``play`` section, threads, and the files it
    names: a readable consent file, and a sessions root that is a directory or can be one."""
    require_top(cfg, ("env", "cog", "play", "threads"))
    _, cog = parse(cfg)
    if cog.acuity != "pyramid":  # the page draws the glimpse itself (play/static/glimpse.js), as the pyramid
        raise bad("cog.acuity", cog.acuity, "'pyramid' in the play app (its page draws the pyramid's blur only)")
    settings = SessionConfig.from_cfg(cfg["play"])
    threads_of(cfg, "threads")
    if settings.consent is not None:
        try:
            Path(settings.consent).read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise bad(
                "play.consent", settings.consent, f"a readable text file (HTML) ({type(error).__name__})"
            ) from None
    root = Path(settings.root)
    if root.exists() and not root.is_dir():
        raise bad("play.root", settings.root, "a directory (this path is a file)")
    return settings
