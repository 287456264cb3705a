"""``python -m cogmodel.play [overrides]``: serve the game for people to play as B.

Starts the web server on ``play.host``:``play.port`` (conf/play.yaml; the ``env`` and ``cog``
groups are the agents' own) and prints its URL, with the experiment token where there is one.
Sessions go to ``play.root``/<participant>/<session>/ (cogmodel/play/session.py). Stop it with
Ctrl-C; a session broken by a stop or a crash goes on at its next episode when the page is
reloaded on a restarted server.
"""

from __future__ import annotations

import socket

import hydra
import torch
import uvicorn
from omegaconf import DictConfig, OmegaConf

from cogmodel.checked import once
from cogmodel.play.check import check_play_app
from cogmodel.play.server import PlayServer


@hydra.main(config_path="pkg://cogmodel.conf", config_name="play", version_base="1.3")
def main(cfg: DictConfig) -> None:
    settings = once("play", cfg, lambda: check_play_app(cfg, bind=True))  # checked before Hydra wrote anything: taken
    torch.set_num_threads(cfg.threads)
    server = PlayServer(OmegaConf.to_container(cfg, resolve=True))
    # Bind first, so port 0 can print the port it got and the URL is right before anyone opens it.
    family = socket.AF_INET6 if ":" in settings.host else socket.AF_INET
    # proto named: asyncio sets TCP_NODELAY only on IPPROTO_TCP sockets, and without it every
    # answer written in two parts waits out the client's delayed ACK (40 ms a request).
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((settings.host, settings.port))
    sock.listen(2048)  # before the URL is printed: a client that reads it at once can connect
    port = sock.getsockname()[1]
    shown = f"[{settings.host}]" if ":" in settings.host else settings.host
    query = f"?token={settings.token}" if settings.token else ""
    print(f"cogmodel.play serving at http://{shown}:{port}/{query}", flush=True)
    # The app answers only to Host headers at the port bound (port 0: the one chosen).
    config = uvicorn.Config(server.app(port), log_level="warning", access_log=False)
    uvicorn.Server(config).run(sockets=[sock])


if __name__ == "__main__":
    main()
