"""The play app's web server: the page, and a small JSON API over :class:`Session`.

Starlette on uvicorn, one process and one thread: every request runs to its end before the
next starts (each is a millisecond of engine work and an fsync), so a session's steps never
race. Routes (every one carries ``?token=...`` when ``play.token`` is set)::

    GET  /                                         the page (static/index.html)
    GET  /play.js, /glimpse.js                     its scripts
    GET  /api/setup                                the game and eyes the page draws: sprites,
                                                   the glimpse's geometry, the consent text
    POST /api/sessions                             {participant} -> a new session and its secret
    POST /api/sessions/<participant>/<session>/state     {secret}
    POST /api/sessions/<participant>/<session>/episodes  {secret, episode}
    POST /api/sessions/<participant>/<session>/steps     {secret, episode, step, move,
                                                          gaze_deg, rt_ms, pointer}

No route takes a file path: the page's files are a fixed set, participant ids match
:data:`cogmodel.play.record.PARTICIPANT` and session names :data:`~cogmodel.play.record.SESSION_NAME`.
A request that cannot be taken (malformed, oversized, out of order, replayed, a move after its
episode's end, a wrong secret or token) gets a 4xx with ``{"error": message}`` and changes nothing.
Nothing but the participant id is stored of a person: no address, no user agent (uvicorn's
access log is off).
"""

from __future__ import annotations

import base64
import contextlib
import json
import secrets
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from cogmodel import rundir
from cogmodel.config import CogConfig, EnvConfig, parse
from cogmodel.env.sprites import draw_sprites
from cogmodel.evaluate.people import SESSION as SESSION_FILE
from cogmodel.play.record import PARTICIPANT, SESSION_NAME
from cogmodel.play.session import LOG, Refused, Session
from cogmodel.settings import SessionConfig

STATIC = {  # the page's files, by URL path: the only files the server reads on request
    "/": ("index.html", "text/html; charset=utf-8"),
    "/play.js": ("play.js", "text/javascript; charset=utf-8"),
    "/glimpse.js": ("glimpse.js", "text/javascript; charset=utf-8"),
}


def static_text(name: str) -> str:
    return resources.files("cogmodel.play").joinpath("static", name).read_text()


def consent_text(settings: SessionConfig) -> str:
    """The information and consent screen's HTML: ``play.consent``, or the packaged one."""
    if settings.consent is None:
        return static_text("consent.html")
    return Path(settings.consent).read_text()


def setup(env: EnvConfig, cog: CogConfig, settings: SessionConfig) -> dict[str, Any]:
    """What the page needs to draw B's view: every cell type's sprite (RGB in [0, 1], float32
    little-endian in base64, (type, channel, y, x) order: the exact values the engine draws
    from), the image and glimpse geometry, the rewards and the session's episodes."""
    return {
        "width": env.width,
        "height": env.height,
        "cell_px": env.cell_px,
        "px_per_deg": env.px_per_deg,
        "patch_px": cog.patch_px,
        "n_scales": cog.n_scales,
        "block_px": [cog.block_px(i) for i in range(cog.n_scales)],
        "rho_smear": cog.rho_smear,
        "max_steps": env.max_steps,
        "rewards": {
            "stag_together": env.reward_stag_together,
            "stag_alone": env.reward_stag_alone,
            "plant": env.reward_plant,
            "move_cost": env.move_cost,
        },
        "sprites": base64.b64encode(draw_sprites(env.cell_px).numpy().astype("<f4").tobytes()).decode(),
        "practice": settings.practice,
        "episodes": settings.episodes,
        "consent": consent_text(settings),
    }


def played(config: dict) -> dict:
    """What a session was played at: a restarted server goes on with a session only at these."""
    return {
        **{k: config[k] for k in ("env", "cog", "seed")},
        "play": {k: config["play"][k] for k in ("practice", "episodes", "seed", "practice_seed")},
    }


class PlayServer:
    """The routes' state: the settings, the sessions in memory (loaded from disk on first use
    after a restart) and the setup the page reads."""

    def __init__(self, config: dict):
        """``config``: the play app's composed config, plain and resolved (checked by
        cogmodel.play.check.check_play_app); its sessions' ``seed`` is ``play.seed``."""
        self.config = {**config, "seed": config["play"]["seed"]}
        env, cog = self.env, self.cog = parse(config)
        settings = self.settings = SessionConfig.from_cfg(config["play"])
        self.root = Path(settings.root)
        self.sessions: dict[tuple[str, str], Session] = {}
        self.setup_json = json.dumps(setup(env, cog, settings))
        self.pages = {path: (static_text(name), kind) for path, (name, kind) in STATIC.items()}

    def app(self) -> Starlette:
        routes = [Route(path, self.page) for path in STATIC]
        routes += [
            Route("/api/setup", self.api_setup),
            Route("/api/sessions", self.api_create, methods=["POST"]),
            Route("/api/sessions/{participant}/{session}/{action}", self.api_session, methods=["POST"]),
        ]
        return Starlette(routes=routes, lifespan=self.lifespan)

    @contextlib.asynccontextmanager
    async def lifespan(self, app: Starlette):
        self.recover()
        yield
        for session in self.sessions.values():  # a stopped server leaves every session's tables whole
            session.write_tables()
            session.close()

    def recover(self) -> list[Path]:
        """Bring every session under ``play.root`` whose log is newer than its tables (a crash
        cut it short) to its tables, its broken episode marked interrupted; the directories."""
        done = []
        for meta in sorted(self.root.glob(f"*/s*/{SESSION_FILE}")):
            directory = meta.parent
            log, table = directory / LOG, directory / rundir.STEPS
            if log.is_file() and (not table.is_file() or log.stat().st_mtime > table.stat().st_mtime):
                session = Session.load(directory)
                session.write_tables()
                session.close()
                done.append(directory)
        return done

    # ---- checks ------------------------------------------------------------------------------

    def _token(self, request: Request) -> None:
        token = self.settings.token
        given = request.query_params.get("token", "")
        if token is not None and not secrets.compare_digest(given.encode(), token.encode()):
            raise Refused(403, "this server needs its experiment token: open the URL it printed")

    async def _body(self, request: Request) -> dict[str, Any]:
        """The request's JSON object, read up to ``play.max_request_kb``."""
        limit = self.settings.max_request_kb * 1024
        declared = request.headers.get("content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            raise Refused(413, f"the request body is over {self.settings.max_request_kb} KiB (play.max_request_kb)")
        body = bytearray()
        async for chunk in request.stream():
            body += chunk
            if len(body) > limit:
                raise Refused(413, f"the request body is over {self.settings.max_request_kb} KiB (play.max_request_kb)")
        try:
            data = json.loads(body)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise Refused(400, "the request body is not JSON") from None
        if not isinstance(data, dict):
            raise Refused(400, "the request body is not a JSON object")
        return data

    def _session(self, participant: str, name: str) -> Session:
        if not PARTICIPANT.fullmatch(participant) or not SESSION_NAME.fullmatch(name):
            raise Refused(404, "no such session")
        key = (participant, name)
        if key not in self.sessions:
            directory = self.root / participant / name
            if not (directory / SESSION_FILE).is_file():
                raise Refused(404, "no such session")
            session = Session.load(directory)
            differ = rundir.differences(played(session.config), played(self.config))
            if differ:
                session.close()
                shown = "; ".join(f"{key}: saved {a!r}, now {b!r}" for key, a, b in differ)
                raise Refused(
                    409,
                    f"session {participant}/{name} was made at another config ({shown}): serve it at its own config",
                )
            self.sessions[key] = session
        return self.sessions[key]

    # ---- routes ------------------------------------------------------------------------------

    async def page(self, request: Request) -> Response:
        try:
            self._token(request)
        except Refused as refused:
            return Response(str(refused), status_code=refused.status, media_type="text/plain")
        text, kind = self.pages[request.url.path]
        return Response(text, media_type=kind, headers={"Cache-Control": "no-store"})

    async def api_setup(self, request: Request) -> Response:
        return await self._answer(request, lambda: Response(self.setup_json, media_type="application/json"))

    async def api_create(self, request: Request) -> Response:
        async def create() -> dict[str, Any]:
            body = await self._body(request)
            participant = body.get("participant")
            if not isinstance(participant, str) or not PARTICIPANT.fullmatch(participant):
                raise Refused(
                    422,
                    f"'participant' = {participant!r} is invalid: allowed 1 to 32 letters, digits, '_' "
                    "or '-', starting with a letter or digit",
                )
            session, secret = Session.create(self.root, participant, self.config)
            self.sessions[(participant, session.meta["session"])] = session
            return {**session.state(), "secret": secret}

        return await self._answer(request, create)

    async def api_session(self, request: Request) -> Response:
        async def act() -> dict[str, Any]:
            action = request.path_params["action"]
            if action not in ("state", "episodes", "steps"):
                raise Refused(404, f"no such action {action!r}: allowed state, episodes, steps")
            session = self._session(request.path_params["participant"], request.path_params["session"])
            body = await self._body(request)
            session.check_secret(body.get("secret"))
            if action == "state":
                return session.state()
            if action == "episodes":
                return session.start(body.get("episode"))
            return session.step(body)

        return await self._answer(request, act)

    async def _answer(self, request: Request, work) -> Response:
        try:
            self._token(request)
            result = work()
            if hasattr(result, "__await__"):
                result = await result
        except Refused as refused:
            return JSONResponse({"error": str(refused)}, status_code=refused.status)
        return result if isinstance(result, Response) else JSONResponse(result)
