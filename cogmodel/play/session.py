"""A participant's session on disk: made once, each step durable before it is acknowledged.

Layout of ``<play.root>/<participant>/<session>/`` (the session named s1, s2, ... by the
server, each directory made exclusively, so no session ever overwrites another)::

    config.yaml            the composed play config (env, cog, play), resolved
    session.json           participant, session, the hash of its secret, its state
    steps.jsonl            the log: each episode's start and end and each recorded step with
                           the pointer samples sent with it, appended and fsynced (once) before
                           the step is acknowledged; a kill -9 loses at most the step in
                           flight, whose line a restart cuts off
    eval_steps.parquet     the evaluation's step table (cogmodel/play/record.py), written from
    eval_episodes.parquet  the logs when the session ends, when the server stops, and when a
    pointer.parquet        server starts (for every session a crash left unfinished)

A session goes through episodes ``k = 0, 1, ...``: the first ``play.practice`` are practice
(played on boards seeded ``play.practice_seed + k``, never recorded), then ``play.episodes``
recorded ones (recorded episode ``j = k - play.practice`` on the board seeded ``play.seed + j``).
A session loaded from disk (a restarted server) marks an episode that started and never ended
as interrupted, in the log and the tables, and goes on at the next episode.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import secrets
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from cogmodel import rundir
from cogmodel.config import parse
from cogmodel.evaluate.people import POINTER
from cogmodel.evaluate.people import SESSION as SESSION_FILE
from cogmodel.evaluate.runs import identity
from cogmodel.play.record import Episode, person_engine, pointer_table, session_tables
from cogmodel.settings import SessionConfig

LOG = "steps.jsonl"
MAX_SAMPLES = 20000  # pointer samples one step may carry: over 5 min at 60 Hz


class Refused(ValueError):
    """A request that cannot be taken; ``status`` is its HTTP status (4xx)."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def _digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def _append(handle, lines: list[dict[str, Any]]) -> None:
    """Append JSON ``lines`` to an open log and force them to disk."""
    handle.write("".join(json.dumps(line) + "\n" for line in lines))
    handle.flush()
    os.fsync(handle.fileno())


def _read_log(path: Path) -> list[dict[str, Any]]:
    """A log's lines. A last line cut by a crash (after the last newline) is the step in
    flight, never acknowledged: it is cut off the file, so the next line starts whole."""
    if not path.is_file():
        return []
    data = path.read_bytes()
    whole = data[: data.rfind(b"\n") + 1]
    if len(whole) < len(data):
        with open(path, "r+b") as handle:
            handle.truncate(len(whole))
    out = []
    for i, line in enumerate(whole.decode().splitlines()):
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            raise ValueError(f"{path}, line {i + 1}, is not JSON: the log is damaged") from None
    return out


class Session:
    """One participant's session: its directory, its logs and the episode being played."""

    def __init__(self, directory: Path, config: dict):
        self.dir, self.config = directory, config
        self.env, self.cog = parse(config)
        # A session made before a server key existed (its config.yaml lacks it) loads at the
        # key's default: those keys set the server, never how a session is played (played()).
        defaults = {f.name: f.metadata["default"] for f in fields(SessionConfig)}
        self.settings = SessionConfig.from_cfg({**defaults, **config["play"]})
        self.meta = json.loads((directory / SESSION_FILE).read_text())
        self.identity = identity(OmegaConf.create(config), directory)
        self.rows: list[dict[str, Any]] = []  # recorded steps
        self.pointer: list[dict[str, Any]] = []  # pointer batches of recorded steps
        self.next = 0  # the episode to start next
        self.episode: Episode | None = None
        self.engine = person_engine(self.env, self.cog)  # made once: its sprites and tables take a while
        self.number = -1  # the episode being played
        self.returns: dict[int, float] = {}  # recorded episode -> return, those that ended
        self._log = None

    @property
    def total(self) -> int:
        return self.settings.practice + self.settings.episodes

    @classmethod
    def create(cls, root: Path, participant: str, config: dict) -> tuple[Session, str]:
        """A new session of ``participant`` under ``root`` at the play app's ``config`` (plain,
        resolved: ``env``, ``cog``, ``play``, ``seed``) and its secret (which every later request
        of the session must carry; only its hash is stored)."""
        person = root / participant
        person.mkdir(parents=True, exist_ok=True)
        for n in range(1, 10**6):
            directory = person / f"s{n}"
            try:
                directory.mkdir()  # exclusive: two servers or requests never share a session
                break
            except FileExistsError:
                continue
        else:
            raise Refused(409, f"participant {participant!r} has no free session name left")
        secret = secrets.token_urlsafe(24)
        OmegaConf.save(OmegaConf.create(config), directory / rundir.CONFIG)
        meta = {
            "participant": participant,
            "session": directory.name,
            "secret_sha256": _digest(secret),
            "created_s": time.time(),
        }
        rundir.write_json(meta, directory / SESSION_FILE)
        return cls.load(directory), secret

    @classmethod
    def load(cls, directory: Path) -> Session:
        """The session in ``directory``, at its own config, as its log leaves it. An episode
        started and never ended is marked interrupted (logged, so a second load finds it so)
        and the session goes on at the next episode."""
        session = cls(directory, OmegaConf.to_container(rundir.read_config(directory / rundir.CONFIG), resolve=True))
        settings = session.settings
        started, ended, interrupted = -1, set(), set()
        for line in _read_log(directory / LOG):
            if line["kind"] == "start":
                started = line["episode"]
            elif line["kind"] == "end":
                ended.add(line["episode"])
                if "return" in line:
                    session.returns[line["game"]] = line["return"]
            elif line["kind"] == "interrupted":
                interrupted.add(line["episode"])
            else:
                session.rows.append(line["row"])
                session.pointer.append(line["pointer"])
        session._open()
        broke = started >= 0 and started not in ended and started not in interrupted
        if broke:
            _append(session._log, [{"kind": "interrupted", "episode": started}])
            interrupted.add(started)
        broken = {k - settings.practice for k in interrupted}
        for row in session.rows:
            row["interrupted"] = row["game"] in broken
        session.next = started + 1
        if broke:  # the tables say so too; tables a crash left stale otherwise: the server's recover()
            session.write_tables()
        return session

    def _open(self) -> None:
        self._log = open(self.dir / LOG, "a")  # noqa: SIM115  (held open: one fsync per step)

    def close(self) -> None:
        if self._log is not None:
            self._log.close()

    def check_secret(self, secret: Any) -> None:
        # ASCII only: a secret is token_urlsafe, and a lone surrogate (JSON "\ud800") would not
        # even encode for hashing.
        if not (isinstance(secret, str) and secret.isascii()) or not secrets.compare_digest(
            _digest(secret), self.meta["secret_sha256"]
        ):
            raise Refused(403, "the session's secret is missing or wrong")

    def state(self) -> dict[str, Any]:
        """Where the session stands: the next episode, the one being played (with its step,
        board and return so far), whether it is finished, the recorded return so far."""
        playing = self.episode is not None and not self.episode.done
        out = {
            "participant": self.meta["participant"],
            "session": self.meta["session"],
            "next_episode": self.next,
            "playing": self.number if playing else None,
            "practice": self.settings.practice,
            "episodes": self.settings.episodes,
            "finished": self.next >= self.total and not playing,
            "session_return": sum(self.returns.values()),
        }
        if playing:  # a page reloaded mid-episode (the server still up) goes on at this step
            out.update(step=self.episode.t, board=self.episode.board(), episode_return=self.episode.ret)
        return out

    def start(self, k: Any) -> dict[str, Any]:
        """Start episode ``k``, which must be the next one; returns its board."""
        if isinstance(k, bool) or not isinstance(k, int):
            raise Refused(422, f"'episode' = {k!r} is invalid: allowed an integer")
        if self.episode is not None and not self.episode.done:
            raise Refused(409, f"episode {self.number} is being played: finish it before starting another")
        if k != self.next:
            raise Refused(409, f"'episode' = {k} is out of order: the next episode is {self.next}")
        if k >= self.total:
            raise Refused(409, f"the session has {self.total} episodes, all played")
        practice = k < self.settings.practice
        j = k - self.settings.practice
        seed = self.settings.practice_seed + k if practice else self.settings.seed + j
        self.episode = Episode(self.engine, seed, j)
        self.number, self.next = k, k + 1
        _append(self._log, [{"kind": "start", "episode": k}])
        return {"episode": k, "practice": practice, "step": 0, "board": self.episode.board()}

    def step(self, body: dict[str, Any]) -> dict[str, Any]:
        """One step of the episode being played, from a request body checked here; durable
        (logged and fsynced) before it returns."""
        k, t, move = body.get("episode"), body.get("step"), body.get("move")
        for name, value in (("episode", k), ("step", t), ("move", move)):
            if isinstance(value, bool) or not isinstance(value, int):
                raise Refused(422, f"'{name}' = {value!r} is invalid: allowed an integer")
        gaze, rt = body.get("gaze_deg"), body.get("rt_ms")
        if not (isinstance(gaze, list) and len(gaze) == 2 and all(_finite(v) for v in gaze)):
            raise Refused(422, f"'gaze_deg' = {gaze!r} is invalid: allowed [x, y], two finite numbers (degrees)")
        if not _finite(rt) or rt < 0:
            raise Refused(422, f"'rt_ms' = {rt!r} is invalid: allowed a finite number >= 0 (ms)")
        samples = body.get("pointer", [])
        if not isinstance(samples, list) or len(samples) > MAX_SAMPLES:
            raise Refused(422, f"'pointer' is invalid: allowed a list of at most {MAX_SAMPLES} samples")
        for sample in samples:
            if not (isinstance(sample, list) and len(sample) == 3 and all(_finite(v) for v in sample)):
                raise Refused(422, f"'pointer' sample {sample!r} is invalid: allowed [t_ms, x_deg, y_deg]")
        if not 0 <= move <= 4:
            raise Refused(422, f"'move' = {move} is invalid: allowed 0..4 (up, down, left, right, stand)")
        episode = self.episode
        if episode is None or k != self.number:
            raise Refused(409, f"'episode' = {k} is not being played (playing: {self.number if episode else None})")
        if episode.done:
            raise Refused(409, f"episode {k} has ended: a move after its end is refused")
        if t != episode.t:
            raise Refused(409, f"'step' = {t} is out of order or a replay: episode {k} is at step {episode.t}")
        wall = time.time()
        row = episode.step(move, float(gaze[0]), float(gaze[1]))
        practice = k < self.settings.practice
        if not practice:
            row.update(
                participant=self.meta["participant"],
                session=self.meta["session"],
                wall_time_s=wall,
                rt_ms=float(rt),
                interrupted=False,
            )
            batch = {"game": episode.game, "step": t, "samples": samples}
            lines = [{"kind": "step", "row": row, "pointer": batch}]
            if episode.done:
                lines.append({"kind": "end", "episode": k, "game": episode.game, "return": episode.ret})
            _append(self._log, lines)
            self.rows.append(row)
            self.pointer.append(batch)
            if episode.done:
                self.returns[episode.game] = episode.ret
                if self.next >= self.total:
                    self.write_tables()
        elif episode.done:
            _append(self._log, [{"kind": "end", "episode": k, "game": episode.game}])
        out = {
            "episode": k,
            "step": episode.t,
            "reward": row["reward"],
            "return": episode.ret,
            "done": episode.done,
            "outcome": row["outcome"],
            "board": episode.board(),
        }
        if episode.done:
            out["state"] = self.state()
        return out

    def write_tables(self) -> None:
        """The evaluation's tables and the pointer's, from the recorded steps so far."""
        if not self.rows:
            return
        steps, episodes = session_tables(self.rows, self.identity, self.cog.fixation_ms)
        rundir.write_table(steps, self.dir / rundir.STEPS)
        rundir.write_table(episodes, self.dir / rundir.EPISODES)
        rundir.write_table(pointer_table(self.pointer), self.dir / POINTER)


def _finite(value: Any) -> bool:
    """A JSON number a float holds: not a bool, not NaN or infinite, not an integer too large for
    a float (10**400 is valid JSON, and math.isfinite raises OverflowError on it)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False
