"""The apps' own settings: the keys every app that plays episodes holds at its top level, and
the play app's server and sessions (the ``play`` group, conf/play/lab.yaml)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from cogmodel.config import DEVICES
from cogmodel.schema import INT_MAX, as_dict, bad, check_key, check_keys, integer, key, require, section_keys


@dataclass(frozen=True)
class PlayConfig:
    """The keys every app that plays episodes has at its top level (conf/baselines.yaml,
    conf/evaluate.yaml, each with its own defaults)."""

    episodes: int = key(None, "episodes per player (baselines) or per run (evaluate)", "episodes", "int", lo=1)
    num_envs: int = key(None, "games stepped together", "games", "int", lo=1)
    seed: int = key(
        None,
        "evaluation game j is seeded seed + j (cogmodel.train: training game i is seeded "
        "seed x train.num_envs + i, and the network and sampling from seed)",
        "",
        "int",
        lo=0,
        note="seed + episodes < 2**63",
    )
    threads: int = key(None, "torch CPU threads", "threads", "int", lo=1)
    device: str = key(
        None,
        "torch device of the games and the network: cpu, cuda or auto",
        "",
        "choice",
        choices=DEVICES,
    )


def check_play(cfg: Any) -> PlayConfig:
    """``episodes``, ``num_envs`` and ``threads`` at least 1, ``seed`` at least 0, and every
    game's seed ``seed + episodes`` below 2**63 (seeds are torch.long)."""
    values = {f.name: check_key(cfg, "", f) for f in fields(PlayConfig) if f.name != "seed"}
    values["seed"] = integer(cfg, "", "seed", 0, INT_MAX - values["episodes"])
    return PlayConfig(**values)


LOOPBACK = ("127.0.0.1", "localhost", "::1")  # play.host values that serve this machine only


@dataclass(frozen=True)
class SessionConfig:
    """People playing B through B's eyes: the play app's server and sessions (cogmodel/play/)."""

    host: str = key(
        "127.0.0.1",
        "address the server listens on and the Host it answers to; this machine's address on a lab "
        "network serves that network and needs play.token",
        "",
        "text",
        note="a host other than 127.0.0.1, localhost or ::1 needs play.token",
    )
    port: int = key(8765, "TCP port the server listens on (0: any free port, printed)", "", "int", lo=0, hi=65535)
    token: str | None = key(
        None, "experiment token every URL must carry (?token=...); null: none, loopback only", "", "optional_text"
    )
    root: str = key("play", "directory of the sessions: <root>/<participant>/<session>/", "", "path")
    consent: str | None = key(
        None,
        "HTML file of the information and consent screen; null: cogmodel/play/static/consent.html",
        "",
        "optional_path",
    )
    practice: int = key(2, "practice episodes before the recorded ones (never recorded)", "episodes", "int", lo=0)
    episodes: int = key(10, "recorded episodes per session", "episodes", "int", lo=1)
    seed: int = key(
        1000000000,
        "recorded episode j is played on the board seeded seed + j (the evaluate app's game j)",
        "",
        "int",
        lo=0,
        note="seed + episodes < 2**63",
    )
    practice_seed: int = key(
        2000000000, "practice episode j is played on the board seeded practice_seed + j", "", "int", lo=0
    )
    max_request_kb: int = key(
        512, "largest request body the server reads (a step's pointer samples included)", "KiB", "int", lo=1
    )
    max_sessions: int = key(
        1000,
        "sessions one server process creates; one more is refused (429) until the server restarts",
        "sessions",
        "int",
        lo=1,
    )

    @classmethod
    def from_cfg(cls, cfg: Any, prefix: str = "play") -> SessionConfig:
        c = as_dict(cfg)
        require(c, prefix, section_keys(cls))
        values = check_keys(cls, c, prefix)
        if values["seed"] > INT_MAX - values["episodes"]:
            raise bad(f"{prefix}.seed", values["seed"], f"an integer <= 2**63 - 1 - {prefix}.episodes")
        if values["practice_seed"] > INT_MAX - values["practice"]:
            raise bad(
                f"{prefix}.practice_seed", values["practice_seed"], f"an integer <= 2**63 - 1 - {prefix}.practice"
            )
        if values["host"] not in LOOPBACK and values["token"] is None:
            raise bad(
                f"{prefix}.token",
                None,
                f"a secret string when {prefix}.host = {values['host']!r} serves beyond this machine "
                f"(participants then open the printed URL, which carries it)",
            )
        return cls(**values)
