"""The play app's server in process: sessions, the evaluation's schema, replays, refusals, resumes."""

from __future__ import annotations

import hashlib
import json
import random
from pathlib import Path

import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf
from starlette.testclient import TestClient

from cogmodel import rundir
from cogmodel.config import parse
from cogmodel.env.engine import OUTCOMES, StagHunt
from cogmodel.evaluate.people import PERSON_COLUMNS, POINTER
from cogmodel.play.check import check_play_app
from cogmodel.play.client import step_body
from cogmodel.play.server import PlayServer
from cogmodel.play.session import LOG
from cogmodel.schema import ConfigError

from conftest import compose_config


def play_config(root: Path, *overrides: str):
    return compose_config([f"play.root={root}", "play.practice=1", "play.episodes=2", *overrides], "play")


def make_server(root: Path, *overrides: str) -> PlayServer:
    cfg = play_config(root, *overrides)
    check_play_app(cfg)
    return PlayServer(OmegaConf.to_container(cfg, resolve=True))


ORIGIN = "http://127.0.0.1:8765"  # the server's own origin at play.port's default: its Host is 127.0.0.1:8765


def serve(server: PlayServer) -> TestClient:
    """A client of ``server``'s app as its page is: at its own origin (TestClient's default Host,
    testserver, is another site's name, which the app refuses)."""
    return TestClient(server.app(), base_url=ORIGIN)


class Player:
    """A scripted participant through the API (the page's requests, with random moves and gaze)."""

    def __init__(self, client: TestClient, participant: str = "p01", seed: int = 0):
        self.client, self.rng = client, random.Random(seed)
        created = client.post("/api/sessions", json={"participant": participant})
        assert created.status_code == 200, created.text
        self.state = created.json()
        self.secret = self.state["secret"]
        self.base = f"/api/sessions/{participant}/{self.state['session']}"
        self.episode, self.step_no = -1, 0

    def start(self) -> dict:
        self.episode += 1
        out = self.client.post(f"{self.base}/episodes", json={"secret": self.secret, "episode": self.episode})
        assert out.status_code == 200, out.text
        self.step_no = 0
        return out.json()

    def step(self) -> dict:
        out = self.client.post(f"{self.base}/steps", json=step_body(self.secret, self.episode, self.step_no, self.rng))
        assert out.status_code == 200, out.text
        self.step_no = out.json()["step"]
        return out.json()

    def play_episode(self) -> dict:
        self.start()
        while not (out := self.step())["done"]:
            pass
        return out


def replay(steps: pd.DataFrame, cfg, seed: int) -> None:
    """Replay every recorded episode through a fresh engine (board seeded ``seed + game``) with
    its rows' moves, gaze actions and gaze points, and check each row's positions, reward and
    outcome against the engine's."""
    env, cog = parse(cfg)
    for game, rows in steps.groupby("game"):
        engine = StagHunt(env, cog, 1, autoreset=False)
        engine.reset(seed + int(game))
        for row in rows.sort_values("step").itertuples():
            landing = torch.tensor([[row.gaze_x_deg, row.gaze_y_deg]]) / engine.gaze.deg_per_unit
            _, reward, done, info = engine.step(torch.tensor([row.move]), torch.tensor([row.gaze_action]), landing)
            assert info["a_pos"][0].tolist() == [row.a_row, row.a_col]
            assert info["b_pos"][0].tolist() == [row.b_row, row.b_col]
            assert info["stag"][0].tolist() == [row.stag_row, row.stag_col]
            assert float(reward[0]) == pytest.approx(row.reward, abs=1e-6)
            assert OUTCOMES[int(info["outcome"][0])] == row.outcome
            assert bool(done[0]) == (row.outcome != "running")


def snapshot(root: Path) -> dict[str, tuple[int, str]]:
    """Every file under ``root``: its size and hash; every directory, as (-1, "dir") (a refused
    request makes no empty participant directory either)."""
    return {
        str(p.relative_to(root)): (p.stat().st_size, hashlib.sha256(p.read_bytes()).hexdigest())
        if p.is_file()
        else (-1, "dir")
        for p in sorted(root.rglob("*"))
    }


def test_a_session_is_recorded_in_the_evaluation_schema_and_replays(tmp_path):
    server = make_server(tmp_path / "play")
    client = serve(server)
    player = Player(client)
    practice = player.play_episode()
    assert not practice["state"]["finished"] and practice["state"]["session_return"] == 0  # practice: not recorded
    session = tmp_path / "play" / "p01" / "s1"
    assert not (session / rundir.STEPS).exists()
    returns = [player.play_episode()["return"] for _ in range(2)]
    final = client.post(f"{player.base}/state", json={"secret": player.secret}).json()
    assert final["finished"] and final["session_return"] == pytest.approx(sum(returns))
    steps, episodes = pd.read_parquet(session / rundir.STEPS), pd.read_parquet(session / rundir.EPISODES)
    # the evaluation's own columns (an agent's, but the intent head's), then the person's
    from cogmodel.evaluate.records import StepRecorder

    engine = StagHunt(*parse(play_config(tmp_path)), 1)
    recorder = StepRecorder(engine)
    engine.reset(0)
    _, r, d, info = engine.step(torch.tensor([4]), torch.tensor([12]))
    recorder(torch.tensor([4]), torch.tensor([12]), r, d, {**info, "game": torch.tensor([0])})
    agent_columns = list(recorder.frame().columns)
    assert [c for c in steps.columns if c in agent_columns] == agent_columns
    assert set(PERSON_COLUMNS) <= set(steps.columns)
    assert not any(c.startswith("intent_") for c in steps.columns)
    assert sorted(steps.game.unique()) == [0, 1] and (steps.episode == 0).all()
    assert (steps.participant == "p01").all() and (steps.session == "s1").all() and not steps.interrupted.any()
    assert episodes["return"].tolist() == pytest.approx(returns)
    assert episodes.length.tolist() == steps.groupby("game").size().tolist()
    pointer = pd.read_parquet(session / POINTER)
    assert list(pointer.columns) == ["game", "step", "t_ms", "x_deg", "y_deg"] and len(pointer) == 4 * len(steps)
    replay(steps, play_config(tmp_path), seed=1000000000)  # play.seed + j: the evaluate app's game j


def test_two_sessions_of_one_participant_never_share_a_directory(tmp_path):
    client = serve(make_server(tmp_path / "play"))
    first, second = Player(client), Player(client)
    assert (first.state["session"], second.state["session"]) == ("s1", "s2")
    assert first.secret != second.secret
    # a session's secret opens that session only
    refused = client.post(f"{first.base}/episodes", json={"secret": second.secret, "episode": 0})
    assert refused.status_code == 403


def hostile_requests(player: Player, big_kb: int, port: int = 8765) -> list[tuple[str, str, object, dict]]:
    """(method, path, JSON body or raw bytes, headers) of requests the server (reached on 127.0.0.1
    at ``port``) must refuse with a 4xx; the headers are the client's own but those given."""
    secret, base, ep = player.secret, player.base, player.episode
    good = step_body(secret, ep, player.step_no, random.Random(1))
    bad = []
    for pid in ("", "a" * 33, "../etc", "p01/../../x", "-lead", "p 01", "p01\x00", ".hidden", 7, None, ["p01"]):
        bad.append(("POST", "/api/sessions", {"participant": pid}))
    for path in (
        "/api/sessions/..%2F..%2Fetc/s1/state",
        "/api/sessions/p01/..%2Fs1/state",
        "/api/sessions/p01/s999/state",
        "/api/sessions/p01/s1/delete",
        "/api/sessions/p01/s1/../../config.yaml",
        "/config.yaml",
        "/static/../session.py",
    ):
        bad.append(("POST", path, {"secret": secret}))
    bad += [
        ("POST", f"{base}/steps", b"{not json"),
        ("POST", f"{base}/steps", b"[1, 2]"),
        ("POST", f"{base}/steps", b"\xff\xfe"),
        ("POST", f"{base}/steps", b"x" * (big_kb * 1024 + 1)),
        ("POST", f"{base}/steps", {**good, "secret": "wrong"}),
        ("POST", f"{base}/steps", {k: v for k, v in good.items() if k != "secret"}),
        ("POST", f"{base}/steps", {**good, "move": 5}),
        ("POST", f"{base}/steps", {**good, "move": "up"}),
        ("POST", f"{base}/steps", {**good, "move": True}),
        ("POST", f"{base}/steps", {**good, "gaze_deg": [0.0]}),
        ("POST", f"{base}/steps", {**good, "gaze_deg": ["a", 0]}),
        ("POST", f"{base}/steps", {**good, "rt_ms": -1}),
        ("POST", f"{base}/steps", {**good, "pointer": [[0, 0]]}),
        ("POST", f"{base}/steps", {**good, "pointer": "many"}),
        ("POST", f"{base}/steps", {**good, "step": player.step_no + 1}),  # out of order
        ("POST", f"{base}/steps", {**good, "step": player.step_no - 1}),  # a replay of the last step
        ("POST", f"{base}/steps", {**good, "episode": ep + 1}),
        ("POST", f"{base}/episodes", {"secret": secret, "episode": ep}),  # the one being played
        ("POST", f"{base}/episodes", {"secret": secret, "episode": ep + 1}),
        ("POST", f"{base}/episodes", {"secret": secret, "episode": "1"}),
        ("GET", f"{base}/steps", None),
    ]
    bad = [(method, path, body, {}) for method, path, body in bad]
    bad += unreadable_bodies(base, good)
    bad += [
        ("POST", f"{base}/steps", {**good, "rt_ms": 10**400}, {}),  # numbers the checks must refuse, not fail on
        ("POST", f"{base}/steps", {**good, "gaze_deg": [10**400, 0]}, {}),
        ("POST", f"{base}/steps", {**good, "pointer": [[0, 10**400, 0]]}, {}),
        ("POST", f"{base}/steps", json.dumps({**good, "rt_ms": "NaN"}).replace('"NaN"', "NaN").encode(), RAW),
        ("POST", f"{base}/steps", json.dumps({**good, "secret": "\ud800"}).encode(), RAW),  # a lone surrogate
    ]
    return bad + [request[:4] for request in foreign_requests(base, good, port)]


RAW = {"Content-Type": "application/json"}


def unreadable_bodies(base: str, good: dict) -> list[tuple[str, str, bytes, dict]]:
    """Bodies the JSON parser cannot take (each a 400 under the default play.max_request_kb):
    too deep for its recursion, a number too long, not UTF-8."""
    return [
        ("POST", "/api/sessions", b"[" * 50000, RAW),
        ("POST", "/api/sessions", b'{"participant": ' + b"[" * 50000, RAW),
        ("POST", f"{base}/steps", b'{"a": ' * 50000 + b"1" + b"}" * 50000, RAW),
        ("POST", "/api/sessions", b'{"participant": ' + b"1" * 5000 + b"}", RAW),
        ("POST", "/api/sessions", '{"participant": "p09"}'.encode("utf-16"), RAW),
        ("POST", "/api/sessions", b'\xef\xbb\xbf{"participant": "p09"}', RAW),
        ("POST", "/api/sessions", b'{"participant": "p0\xe9"}', RAW),
        ("POST", f"{base}/steps", json.dumps(good).encode()[:-1], RAW),
    ]


def foreign_requests(base: str, good: dict, port: int = 8765) -> list[tuple[str, str, object, dict, int]]:
    """Another site's requests, each with a body that would make a session or a step, and the
    status that refuses it: a name rebound to 127.0.0.1 (its Host: 400), a page posting here
    (its Origin: 403), and the "simple" text/plain post a browser sends with no preflight."""
    hosts = ["evil.example", f"evil.example:{port}", f"127.0.0.1:{port + 1}", f"localhost:{port + 1}", "127.0.0.1"]
    hosts += ["", f"[::2]:{port}", f"127.0.0.1.evil.example:{port}", f"[::1]:{port}:1"]
    origins = ["http://evil.example", f"http://evil.example:{port}", f"http://127.0.0.1:{port + 1}", "null"]
    origins += [f"https://127.0.0.1:{port}", f"http://127.0.0.1:{port}.evil.example"]
    out = []
    for host in hosts:
        out.append(("GET", "/api/setup", None, {"Host": host}, 400))
        out.append(("GET", "/", None, {"Host": host}, 400))
        out.append(("POST", "/api/sessions", {"participant": "p09"}, {"Host": host}, 400))
        out.append(("POST", f"{base}/steps", good, {"Host": host}, 400))
    for origin in origins:
        out.append(("GET", "/api/setup", None, {"Origin": origin}, 403))
        out.append(("POST", "/api/sessions", {"participant": "p09"}, {"Origin": origin}, 403))
        text = {"Origin": origin, "Content-Type": "text/plain"}
        out.append(("POST", "/api/sessions", json.dumps({"participant": "p09"}).encode(), text, 403))
        out.append(("POST", f"{base}/steps", json.dumps(good).encode(), text, 403))
    return out


def send(client, method: str, path: str, body: object, headers: dict):
    """One of :func:`hostile_requests` through ``client`` (TestClient or httpx)."""
    kwargs = {"content": body} if isinstance(body, bytes) else {"json": body} if body is not None else {}
    return client.request(method, path, headers=headers, **kwargs)


def test_hostile_requests_get_a_4xx_and_change_no_file(tmp_path):
    root = tmp_path / "play"
    client = serve(make_server(root, "play.max_request_kb=4"))
    player = Player(client)
    player.start()
    for _ in range(3):
        player.step()
    before = snapshot(root)
    requests = hostile_requests(player, big_kb=4)
    assert len(requests) >= 30
    for method, path, body, headers in requests:
        response = send(client, method, path, body, headers)
        assert 400 <= response.status_code < 500, (path, body, headers, response.status_code, response.text)
        if response.headers.get("content-type", "").startswith("application/json"):
            assert response.json()["error"]
        else:
            assert response.text
    assert snapshot(root) == before
    assert player.step()["step"] == 4  # the session goes on where it was


def test_the_sessions_a_server_makes_are_bounded(tmp_path):
    """play.max_sessions: a flood of new sessions (300 from one client in 20 s made 300
    directories) stops at the bound with a 429, and the sessions made go on."""
    root = tmp_path / "play"
    client = serve(make_server(root, "play.max_sessions=3"))
    players = [Player(client, participant=f"p{i:02d}") for i in range(3)]
    before = snapshot(root)
    for i in range(20):
        refused = client.post("/api/sessions", json={"participant": f"q{i:02d}"})
        assert refused.status_code == 429, refused.text
        assert "play.max_sessions" in refused.json()["error"]
    assert snapshot(root) == before
    assert players[2].start()["episode"] == 0  # the sessions made go on
    # a refused request is not a session: invalid ids do not use up the bound
    roomy = serve(make_server(tmp_path / "other", "play.max_sessions=1"))
    assert roomy.post("/api/sessions", json={"participant": "../x"}).status_code == 422
    Player(roomy)


def test_the_default_bound_leaves_a_real_study_untouched():
    from cogmodel.settings import SessionConfig

    assert SessionConfig.from_cfg(play_config(Path("play"))["play"]).max_sessions >= 1000


@pytest.mark.parametrize("practice,label", [(0, "Start the first episode"), (1, "Start the practice")])
def test_the_begin_button_follows_play_practice(tmp_path, practice, label):
    client = serve(make_server(tmp_path / "play", f"play.practice={practice}"))
    assert client.get("/api/setup").json()["begin"] == label
    assert "Start the practice" not in client.get("/").text  # the page's own label is the setup's
    assert "s.begin" in client.get("/play.js").text


def test_a_session_made_before_a_server_key_existed_goes_on(tmp_path):
    root = tmp_path / "play"
    player = Player(serve(make_server(root)))
    player.start()
    saved = root / "p01" / "s1" / rundir.CONFIG
    config = OmegaConf.load(saved)
    del config.play["max_sessions"]  # a server key added after the session was made
    OmegaConf.save(config, saved)
    player.client = serve(make_server(root))
    state = player.client.post(f"{player.base}/state", json={"secret": player.secret})
    assert state.status_code == 200 and state.json()["next_episode"] == 1


def test_another_sites_requests_and_unreadable_bodies_are_refused_and_write_nothing(tmp_path):
    """Each at its exact status, under the default play.max_request_kb (so the parser reads
    the deep bodies), with its message; the page's own origin still goes through."""
    root = tmp_path / "play"
    client = serve(make_server(root))
    player = Player(client)
    player.start()
    player.step()
    good = step_body(player.secret, player.episode, player.step_no, random.Random(1))
    before = snapshot(root)
    requests = [(*r, 400) for r in unreadable_bodies(player.base, good)] + foreign_requests(player.base, good)
    for method, path, body, headers, status in requests:
        response = send(client, method, path, body, headers)
        assert response.status_code == status, (path, headers, response.status_code, response.text)
        assert response.text  # a message: TrustedHostMiddleware's own, or the app's
        if path.startswith("/api/") and "Host" not in headers:
            assert response.json()["error"]
    assert snapshot(root) == before
    assert not (root / "p09").exists()
    own = {"Origin": ORIGIN, "Content-Type": "text/plain"}  # the page's own origin, any content type
    assert send(client, "POST", f"{player.base}/steps", json.dumps(good).encode(), own).status_code == 200
    for host in ("localhost:8765", "[::1]:8765", "LOCALHOST:8765"):
        assert client.get("/api/setup", headers={"Host": host}).status_code == 200
    assert client.get("/api/setup", headers={"Host": "[::1]:8765", "Origin": "http://[::1]:8765"}).status_code == 200


def test_play_host_is_served_beside_the_loopback_names(tmp_path):
    client = serve(make_server(tmp_path / "play", "play.host=192.0.2.7", "play.token=t"))
    assert client.get("/api/setup?token=t", headers={"Host": "192.0.2.7:8765"}).status_code == 200
    assert client.get("/api/setup?token=t", headers={"Host": "192.0.2.8:8765"}).status_code == 400
    assert client.get("/api/setup?token=t").status_code == 200
    assert client.get("/api/setup", headers={"Host": "192.0.2.7:8765"}).status_code == 403  # the token still


def test_a_move_after_the_episode_ended_is_refused(tmp_path):
    client = serve(make_server(tmp_path / "play"))
    player = Player(client)
    end = player.play_episode()
    late = client.post(f"{player.base}/steps", json=step_body(player.secret, 0, end["step"], random.Random(0)))
    assert late.status_code == 409 and "has ended" in late.json()["error"]


def test_a_restarted_server_marks_the_broken_episode_interrupted_and_goes_on(tmp_path):
    root = tmp_path / "play"
    player = Player(serve(make_server(root)))
    player.play_episode()  # practice
    player.play_episode()  # recorded game 0
    player.start()  # recorded game 1, broken off after three steps
    for _ in range(3):
        player.step()
    session = root / "p01" / "s1"
    with open(session / LOG, "a") as log:
        log.write('{"kind": "step", "row": {"cut')  # the step in flight when the server was killed
    player.client = serve(make_server(root))  # a new server process, the same disk
    state = player.client.post(f"{player.base}/state", json={"secret": player.secret}).json()
    assert state["next_episode"] == 3 and state["finished"]
    steps, episodes = pd.read_parquet(session / rundir.STEPS), pd.read_parquet(session / rundir.EPISODES)
    assert steps[steps.game == 1].interrupted.all() and len(steps[steps.game == 1]) == 3
    assert not steps[steps.game == 0].interrupted.any()
    assert episodes.outcome.tolist()[1] == "interrupted"
    # loading it again finds it the same (the mark is in the log)
    again = serve(make_server(root))
    assert again.post(f"{player.base}/state", json={"secret": player.secret}).json() == state
    assert sum(json.loads(line)["kind"] == "interrupted" for line in (session / LOG).read_text().splitlines()) == 1


def test_a_restarted_server_at_another_config_refuses_a_session_made_at_this_one(tmp_path):
    player = Player(serve(make_server(tmp_path / "play")))
    player.start()
    player.step()
    other = serve(make_server(tmp_path / "play", "cog.rho_smear=0.6"))
    refused = other.post(f"{player.base}/state", json={"secret": player.secret})
    assert refused.status_code == 409 and "cog.rho_smear: saved 0.3, now 0.6" in refused.json()["error"]


def test_the_token_guards_every_route(tmp_path):
    client = serve(make_server(tmp_path / "play", "play.token=lab-secret"))
    assert client.get("/").status_code == 403
    assert client.get("/api/setup").status_code == 403
    assert client.post("/api/sessions", json={"participant": "p01"}).status_code == 403
    assert client.get("/?token=lab-secret").status_code == 200
    assert client.post("/api/sessions?token=lab-secret", json={"participant": "p01"}).status_code == 200


@pytest.mark.parametrize(
    "override,message",
    [
        ("play.host=0.0.0.0", "config key 'play.token' = None is invalid"),
        ("play.port=70000", "config key 'play.port' = 70000 is invalid"),
        ("play.episodes=0", "config key 'play.episodes' = 0 is invalid"),
        ("play.max_sessions=0", "config key 'play.max_sessions' = 0 is invalid: allowed an integer >= 1"),
        ("play.consent=/nonexistent/consent.html", "config key 'play.consent' = '/nonexistent/consent.html'"),
        ("play.root=''", "config key 'play.root' = '' is invalid"),
        ("cog.acuity=eccentricity", "config key 'cog.acuity' = 'eccentricity' is invalid: allowed 'pyramid'"),
    ],
)
def test_bad_play_config_is_refused(tmp_path, override, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(".", r"\.")):
        check_play_app(play_config(tmp_path, override))


def test_the_glimpse_as_seen_shows_the_finest_patch_everywhere():
    """cogmodel.vision.glimpse.as_seen against a plain per-pixel reading of the pyramid."""
    from cogmodel.vision.glimpse import as_seen

    env, cog = parse(play_config(Path("play")))
    engine = StagHunt(env, cog, 1)
    engine.reset(3)
    gaze = torch.tensor([[0.13, -0.41]])
    pyramid = engine.sensor.from_image(engine.images(), gaze)[0]
    origins, block = engine.sensor.origins(gaze)[0], engine.sensor.block
    seen = as_seen(pyramid, origins, block, env.image_px)
    p = cog.patch_px
    for y in range(0, env.image_px[0], 7):
        for x in range(0, env.image_px[1], 5):
            want = torch.zeros(3)
            for i in range(cog.n_scales):
                k = int(block[i])
                px, py = x // k - int(origins[i, 0]), y // k - int(origins[i, 1])
                if 0 <= px < p and 0 <= py < p:
                    want = pyramid[3 * i : 3 * i + 3, py, px]
                    break
            assert seen[:, y, x].tolist() == want.tolist(), (x, y)


def test_a_page_reloaded_mid_episode_goes_on_at_its_step(tmp_path):
    client = serve(make_server(tmp_path / "play"))
    player = Player(client)
    board = player.start()["board"]
    assert client.post(f"{player.base}/state", json={"secret": player.secret}).json()["board"] == board
    out = player.step()
    state = client.post(f"{player.base}/state", json={"secret": player.secret}).json()
    assert (state["playing"], state["step"], state["board"]) == (0, 1, out["board"])
    assert state["episode_return"] == pytest.approx(out["return"])
    assert player.step()["step"] == 2  # the reloaded page's next step is taken
