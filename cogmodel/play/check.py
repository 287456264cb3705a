"""The play app's check (conf/play.yaml), run by the Hydra callback before Hydra writes anything
(cogmodel/callback.py)."""

from __future__ import annotations

import errno
import socket
from pathlib import Path
from typing import Any

from cogmodel.config import parse
from cogmodel.memory import threads_of
from cogmodel.schema import bad, require_top
from cogmodel.settings import SessionConfig


def check_play_app(cfg: Any, bind: bool = False) -> SessionConfig:
    """conf/play.yaml: the game and eyes, the ``play`` section, threads, and the files it
    names: a readable consent file, and a sessions root that is a directory or can be one;
    ``bind`` (the app's own check): ``play.host``:``play.port`` can be bound (:func:`check_bind`)."""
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
    if bind:
        check_bind(settings)
    return settings


def check_bind(settings: SessionConfig) -> None:
    """The server's address can be bound now: the port free (or 0), the host one of this
    machine's. Bound as the app binds it (cogmodel/play/__main__.py) and let go at once."""
    family = socket.AF_INET6 if ":" in settings.host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((settings.host, settings.port))
    except OSError as error:
        why = error.strerror or type(error).__name__
        if error.errno in (errno.EADDRINUSE, errno.EACCES):
            raise bad(
                "play.port", settings.port, f"a port free on {settings.host} for this user, or 0 (any free port; {why})"
            ) from None
        raise bad(
            "play.host", settings.host, f"an address of this machine, such as 127.0.0.1 or 0.0.0.0 ({why})"
        ) from None
