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
Before any route, two middlewares take every request (:meth:`PlayServer.app`): its ``Host``
must name this server (the loopback names or ``play.host``, at the port it is reached on; 400
otherwise), so a page on another site whose name is rebound to 127.0.0.1 reaches nothing, and
any ``Origin`` must be this server's own (403), so another site's page cannot post to it, and the
token must be right (403). A request that cannot be taken (malformed, oversized, out of order,
replayed, a move after its episode's end, a wrong secret, one session over ``play.max_sessions``)
gets a 4xx with ``{"error": message}`` (plain text off the API) and changes nothing: each route
raises :class:`~cogmodel.play.session.Refused` and :func:`refusal` answers it.
Nothing but the participant id is stored of a person: no address, no user agent (uvicorn's
access log is off).
"""

from __future__ import annotations

import base64
import contextlib
import json
import re
import secrets
import socket
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route
from starlette.types import ASGIApp, Receive, Scope, Send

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


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")  # as a Host header names this machine
WILDCARD = ("0.0.0.0", "::")  # play.host values that listen on every address of the machine
HOST = re.compile(r"(?P<name>\[[0-9A-Fa-f:.]+\]|[^\[\]:]+)(?::(?P<port>[0-9]{1,5}))?")  # name[:port]
DIGITS = re.compile(r"[0-9]+")  # ASCII only: str.isdigit() takes "²", which int() refuses


def host_name(host: str) -> str:
    """``host`` as a ``Host`` header names it: lower case, an IPv6 address in brackets."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host.lower()


def served_names(host: str) -> list[str]:
    """The names a browser reaches a server listening on ``host`` (``play.host``) by: the
    loopback names, and ``host`` itself; for a wildcard ``host`` (0.0.0.0, ::), the machine's own
    name and fully qualified name and the addresses they resolve to, which is all a server
    can know of its names (an alias or another address: listen on it, play.host=<it>)."""
    names = list(LOOPBACK_NAMES)
    if host in WILDCARD:
        own = {socket.gethostname(), socket.getfqdn()}
        for name in sorted(own):
            with contextlib.suppress(OSError):
                own |= {info[4][0] for info in socket.getaddrinfo(name, None) if "%" not in info[4][0]}
        extra = sorted(own)
    else:
        extra = [host]
    names += [n for n in map(host_name, extra) if n and n not in names]
    return names


def refusal(request: Request, exc: Exception) -> Response:
    """A refused request's answer (the app's exception handler for :class:`Refused` and
    Starlette's own 404s and 405s, and the middlewares' answer): ``{"error": message}`` on the
    API, the message as plain text on the page's paths."""
    if isinstance(exc, HTTPException):
        status, message, headers = exc.status_code, exc.detail, exc.headers
    else:
        status, message, headers = exc.status, str(exc), None
    if request.url.path.startswith("/api/"):
        return JSONResponse({"error": message}, status_code=status, headers=headers)
    return PlainTextResponse(message, status_code=status, headers=headers)


class Gate:
    """ASGI middleware, inside :class:`TrustedHostMiddleware` (which checks the ``Host``'s name
    only): the ``Host``'s port must be ``port`` (absent: 80, as browsers leave it out), any
    ``Origin`` must be one of ``origins`` and ``?token=`` must be ``token`` where it is set."""

    def __init__(self, app: ASGIApp, port: int, origins: frozenset[str], token: str | None):
        self.app, self.port, self.origins, self.token = app, port, origins, token

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            request = Request(scope)
            try:
                self.check(request)
            except Refused as refused:
                await refusal(request, refused)(scope, receive, send)
                return
        await self.app(scope, receive, send)

    def check(self, request: Request) -> None:
        headers: Headers = request.headers
        host = HOST.fullmatch(headers.get("host", ""))
        port = int(host["port"]) if host and host["port"] else 80
        if host is None or port != self.port:
            raise Refused(400, f"the Host header {headers.get('host')!r} is not this server's port {self.port}")
        origin = headers.get("origin")
        # A browser sends Origin with every cross-site request (and with same-site POSTs): a
        # page elsewhere posting here, even as a "simple" text/plain request, stops here.
        if origin is not None and origin.lower() not in self.origins:
            raise Refused(403, f"the Origin {origin!r} is not this server's: requests come from its own page only")
        if self.token is not None:
            given = request.query_params.get("token", "")
            if not secrets.compare_digest(given.encode(), self.token.encode()):
                raise Refused(403, "this server needs its experiment token: open the URL it printed")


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
        "begin": "Start the practice" if settings.practice else "Start the first episode",  # the button's label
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
        self.created = 0  # sessions this server made: at most play.max_sessions
        self.setup_json = json.dumps(setup(env, cog, settings))
        self.pages = {path: (static_text(name), kind) for path, (name, kind) in STATIC.items()}

    def app(self, port: int | None = None) -> Starlette:
        """The ASGI app, reached on TCP ``port`` (the bound one where ``play.port`` is 0; None:
        ``play.port``): only a ``Host`` of :func:`served_names` at that port and an ``Origin``
        of ``http://`` that ``Host`` (or none) get past its middlewares."""
        port = self.settings.port if port is None else port
        names = served_names(self.settings.host)
        hosts = [f"{name}:{port}" for name in names] + (names if port == 80 else [])
        routes = [Route(path, self.page) for path in STATIC]
        routes += [
            Route("/api/setup", self.api_setup),
            Route("/api/sessions", self.api_create, methods=["POST"]),
            Route("/api/sessions/{participant}/{session}/{action}", self.api_session, methods=["POST"]),
        ]
        middleware = [
            Middleware(TrustedHostMiddleware, allowed_hosts=names, www_redirect=False),
            Middleware(Gate, port=port, origins=frozenset(f"http://{h}" for h in hosts), token=self.settings.token),
        ]
        handlers = {Refused: refusal, HTTPException: refusal}
        return Starlette(routes=routes, middleware=middleware, exception_handlers=handlers, lifespan=self.lifespan)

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

    async def _body(self, request: Request) -> dict[str, Any]:
        """The request's JSON object, read up to ``play.max_request_kb``."""
        limit = self.settings.max_request_kb * 1024
        declared = request.headers.get("content-length")
        if declared is not None and (not DIGITS.fullmatch(declared) or int(declared) > limit):
            raise Refused(413, f"the request body is over {self.settings.max_request_kb} KiB (play.max_request_kb)")
        body = bytearray()
        async for chunk in request.stream():
            body += chunk
            if len(body) > limit:
                raise Refused(413, f"the request body is over {self.settings.max_request_kb} KiB (play.max_request_kb)")
        try:
            text = body.decode("utf-8")  # JSON between programs is UTF-8 (RFC 8259), never UTF-16 or -32
        except UnicodeDecodeError:
            raise Refused(400, "the request body is not UTF-8 text") from None
        try:
            data = json.loads(text)
        except RecursionError:  # the parser recurses per level: 50,000 '[' is 50 KB
            raise Refused(400, "the request body is nested too deep to be read as JSON") from None
        except ValueError as error:  # invalid JSON, or an integer of over 4300 digits
            raise Refused(400, f"the request body is not JSON: {error}") from None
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
        text, kind = self.pages[request.url.path]
        return Response(text, media_type=kind, headers={"Cache-Control": "no-store"})

    async def api_setup(self, request: Request) -> Response:
        return Response(self.setup_json, media_type="application/json")

    async def api_create(self, request: Request) -> Response:
        body = await self._body(request)
        participant = body.get("participant")
        if not isinstance(participant, str) or not PARTICIPANT.fullmatch(participant):
            raise Refused(
                422,
                f"'participant' = {participant!r} is invalid: allowed 1 to 32 letters, digits, '_' "
                "or '-', starting with a letter or digit",
            )
        limit = self.settings.max_sessions
        if self.created >= limit:  # a flood of new sessions fills no disk and no memory
            raise Refused(
                429,
                f"this server has made its {limit} sessions (play.max_sessions): restart it, "
                "with a larger play.max_sessions if the study needs more",
            )
        session, secret = Session.create(self.root, participant, self.config)
        self.created += 1
        self.sessions[(participant, session.meta["session"])] = session
        return JSONResponse({**session.state(), "secret": secret})

    async def api_session(self, request: Request) -> Response:
        action = request.path_params["action"]
        if action not in ("state", "episodes", "steps"):
            raise Refused(404, f"no such action {action!r}: allowed state, episodes, steps")
        session = self._session(request.path_params["participant"], request.path_params["session"])
        body = await self._body(request)
        session.check_secret(body.get("secret"))
        if action == "state":
            return JSONResponse(session.state())
        if action == "episodes":
            return JSONResponse(session.start(body.get("episode")))
        return JSONResponse(session.step(body))
