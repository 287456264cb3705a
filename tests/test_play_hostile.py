"""The tester's hostile cases against a real server on 127.0.0.1 (``python -m cogmodel.play`` at
``play.port=0``, so the Host it accepts is at the port it bound), over loopback with httpx."""

from __future__ import annotations

import json
import random

from test_play import RAW, foreign_requests, send, snapshot, unreadable_bodies

from cogmodel.play.client import serving, step_body, sync_client


def test_a_real_server_refuses_another_sites_requests_floods_and_unreadable_bodies(tmp_path):
    root = tmp_path / "play"
    overrides = [f"play.root={root}", "play.practice=0", "play.episodes=2", "play.port=0", "play.max_sessions=5"]
    with serving(overrides, tmp_path) as (url, _):
        port = int(url.rsplit(":", 1)[1])
        client = sync_client(url)
        # the page's own names at the bound port are served; the page's own origin posts
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}"):
            assert client.get("/api/setup", headers={"Host": host}).status_code == 200, host
        own = {"Origin": url, "Content-Type": "text/plain"}
        created = send(client, "POST", "/api/sessions", json.dumps({"participant": "p01"}).encode(), own)
        assert created.status_code == 200, created.text
        base, secret = f"/api/sessions/p01/{created.json()['session']}", created.json()["secret"]
        assert client.post(f"{base}/episodes", json={"secret": secret, "episode": 0}).status_code == 200
        good = step_body(secret, 0, 0, random.Random(0))
        before = snapshot(root)
        # 1, 2: a foreign Host (DNS rebinding) and a cross-site simple request; 3: unreadable JSON
        requests = foreign_requests(base, good, port) + [(*r, 400) for r in unreadable_bodies(base, good)]
        for method, path, body, headers, status in requests:
            response = send(client, method, path, body, headers)
            assert response.status_code == status, (path, headers, response.status_code, response.text)
        assert snapshot(root) == before
        # 4: a flood of new sessions stops at play.max_sessions (5, one made above)
        codes = [client.post("/api/sessions", json={"participant": f"q{i:02d}"}).status_code for i in range(40)]
        assert codes == [200] * 4 + [429] * 36
        assert len(list(root.glob("*/s*"))) == 5
        # 5: no practice, no "Start the practice"
        assert client.get("/api/setup").json()["begin"] == "Start the first episode"
        assert "Start the practice" not in client.get("/").text
        # the session goes on after all that
        assert client.post(f"{base}/steps", json=good).status_code == 200
        deep = client.post("/api/sessions", content=b"[" * 50000, headers=RAW)
        assert deep.status_code == 400 and "nested too deep" in deep.json()["error"]
