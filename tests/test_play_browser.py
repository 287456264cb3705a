"""The play app as people meet it: a real browser on a real server, its load, and its faults.

Behind the slow marker (about 15, 25, 10 and 30 s on 2 busy cores). The browser is Debian's
chromium (.ci/run installs it with apt where it is missing) driven by Playwright with
``executable_path`` set to it, so nothing downloads at run time.
"""

from __future__ import annotations

import asyncio
import json
import os
import random
import shutil
import signal
import socket

import numpy as np
import pandas as pd
import pytest
import torch
from test_play import Player, hostile_requests, play_config, replay, send, snapshot

from cogmodel import rundir
from cogmodel.config import parse
from cogmodel.env.sprites import draw_sprites, tile_image
from cogmodel.play.client import async_client, play_session, serving, step_body, sync_client
from cogmodel.vision.glimpse import GlimpseSensor, as_seen

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
KEYS = ["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight", " ", "w", "s", "a", "d"]
# Where the docs' screenshot of the gaze-contingent board goes (make play-screenshot); unset: nowhere.
SCREENSHOT = os.environ.get("COGMODEL_PLAY_SCREENSHOT")


def python_view(cfg, board: list[list[int]], gaze_px: list[float]):
    """(pyramid (S * 3, p, p), what a person sees (3, H, W)) by the engine's own sensor."""
    env, cog = parse(cfg)
    sprites = draw_sprites(env.cell_px)
    sensor = GlimpseSensor(env, cog, sprites)
    image = tile_image(torch.tensor([board]), sprites)
    h, w = env.image_px
    gaze = torch.tensor([[gaze_px[0] / (w / 2) - 1, gaze_px[1] / (h / 2) - 1]])
    pyramid = sensor.from_image(image, gaze)[0]
    return pyramid, as_seen(pyramid, sensor.origins(gaze)[0], sensor.block, env.image_px)


def check_pixels(page, cfg) -> None:
    """The page's pyramid equals the sensor's value for value (float32 rounding apart), and its
    canvas shows as_seen of it to the byte (one level where a value sits on a rounding edge)."""
    page.wait_for_timeout(100)  # a few animation frames: the canvas is drawn at the pointer
    got = page.evaluate(
        """() => {
          const pyr = Glimpse.pyramid(state.setup, state.levels, state.mats, state.pointer[0], state.pointer[1]);
          const c = document.getElementById('board');
          return { pointer: state.pointer, board: state.board,
                   patches: pyr.map((l) => Array.from(l.patch)),
                   pixels: Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data) };
        }"""
    )
    pyramid, seen = python_view(cfg, got["board"], got["pointer"])
    s, p = len(got["patches"]), pyramid.shape[-1]
    js = torch.tensor(got["patches"], dtype=torch.float64).view(s * 3, p, p)
    assert (js - pyramid.double()).abs().max() < 1e-5
    h, w = seen.shape[1:]
    canvas = torch.tensor(got["pixels"], dtype=torch.float64).view(h, w, 4)[..., :3].permute(2, 0, 1)
    diff = (canvas - torch.round(seen.double() * 255)).abs()
    assert diff.max() <= 1 and (diff > 0).double().mean() < 1e-3


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_a_person_plays_two_episodes_in_a_real_browser(tmp_path):
    from playwright.sync_api import sync_playwright

    root = tmp_path / "play"
    overrides = [f"play.root={root}", "play.practice=0", "play.episodes=2", "play.port=0"]
    cfg = play_config(root, "play.practice=0")
    rng = np.random.default_rng(0)
    with serving(overrides, tmp_path) as (url, _), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 900, "height": 900})
        errors = []
        page.on("pageerror", errors.append)
        page.goto(url + "/")
        page.click("#agree")
        page.fill("#participant", "p01")
        page.click("#begin")
        page.wait_for_selector("#play.on")
        box = page.locator("#board").bounding_box()
        shown = None
        for episode in range(2):
            for step in range(1, 31):
                x, y = rng.uniform(0.02, 0.98, 2)
                page.mouse.move(box["x"] + x * box["width"], box["y"] + y * box["height"], steps=4)
                if step in (1, 7):
                    check_pixels(page, cfg)
                if episode == 0 and step == 1 and SCREENSHOT:  # the gaze a little above-left of the centre
                    page.mouse.move(box["x"] + 0.42 * box["width"], box["y"] + 0.4 * box["height"], steps=4)
                    page.wait_for_timeout(100)
                    clip = {**box, "y": box["y"] - 30, "height": box["height"] + 30}
                    shown = page.screenshot(path=SCREENSHOT, clip=clip)
                page.wait_for_timeout(30)
                page.keyboard.press(KEYS[rng.integers(len(KEYS))])
                page.wait_for_function(
                    "(s) => document.getElementById('hud').textContent.includes(`step ${s} of`)", arg=step
                )
                if "Episode over" in page.text_content("#message"):
                    break
            page.keyboard.press("Enter")
            if episode == 0:
                page.wait_for_function("document.getElementById('hud').textContent.includes('step 0 of')")
        page.wait_for_selector("#closing.on")
        total = float(page.text_content("#total"))
        browser.close()
    assert not errors
    assert SCREENSHOT is None or shown is not None
    session = root / "p01" / "s1"
    steps, episodes = pd.read_parquet(session / rundir.STEPS), pd.read_parquet(session / rundir.EPISODES)
    assert len(episodes) == 2 and not episodes.interrupted.any()
    assert total == pytest.approx(episodes["return"].sum(), abs=0.005)
    replay(steps, cfg, seed=1000000000)
    # the pointer is sampled at every animation frame: at least 30 Hz over each step
    pointer = pd.read_parquet(session / "pointer.parquet")
    per_step = pointer.groupby(["game", "step"]).t_ms.agg(["count", "min", "max"])
    span = per_step["max"] - per_step["min"]
    assert (per_step["count"][span > 200] / span[span > 200] * 1000).median() >= 30


def test_twenty_sessions_at_once_lose_and_duplicate_no_step(tmp_path):
    root = tmp_path / "play"
    overrides = [f"play.root={root}", "play.practice=0", "play.episodes=10", "play.port=0"]

    async def crowd(url):
        async with async_client() as client:
            return await asyncio.gather(*(play_session(client, url, f"p{i:02d}", 50, seed=i) for i in range(20)))

    with serving(overrides, tmp_path) as (url, _):
        results = asyncio.run(crowd(url))
    for i, (_, latencies) in enumerate(results):
        assert len(latencies) == 50
        log = root / f"p{i:02d}" / "s1" / "steps.jsonl"
        rows = [line["row"] for line in map(json.loads, log.read_text().splitlines()) if line["kind"] == "step"]
        assert len(rows) == 50  # every acknowledged step, once
        assert len({(r["game"], r["step"]) for r in rows}) == 50


def test_kill_9_mid_episode_loses_at_most_the_step_in_flight(tmp_path):
    root = tmp_path / "play"
    overrides = [f"play.root={root}", "play.practice=0", "play.episodes=3", "play.port=0"]
    rng = random.Random(0)
    with serving(overrides, tmp_path) as (url, proc):
        client = sync_client(url)
        created = client.post("/api/sessions", json={"participant": "p01"}).json()
        base, secret = f"/api/sessions/p01/{created['session']}", created["secret"]
        client.post(f"{base}/episodes", json={"secret": secret, "episode": 0}).raise_for_status()
        acked = 0
        for t in range(4):  # B stands on its start cell, which holds no stag and no plant: the episode goes on
            body = {**step_body(secret, 0, t, rng), "move": 4}
            out = client.post(f"{base}/steps", json=body).raise_for_status().json()
            acked += 1
            if out["done"]:
                pytest.skip("the scripted episode ended before the kill")
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with serving(overrides, tmp_path) as (url, _):
        client = sync_client(url)
        state = client.post(f"{base}/state", json={"secret": secret}).json()
        assert state["next_episode"] == 1  # the session goes on at the next episode
        for k in (1, 2):
            client.post(f"{base}/episodes", json={"secret": secret, "episode": k}).raise_for_status()
            t, done = 0, False
            while not done:
                out = client.post(f"{base}/steps", json=step_body(secret, k, t, rng)).raise_for_status().json()
                t, done = out["step"], out["done"]
        # the hostile requests of the in-process test, at the restarted server over loopback
        other = Player(client, participant="p02")
        other.start()
        other.step()
        before = snapshot(root)
        requests = hostile_requests(other, big_kb=512, port=int(url.rsplit(":", 1)[1]))
        for method, path, body, headers in requests:
            assert 400 <= send(client, method, path, body, headers).status_code < 500, (path, body, headers)
        assert len(requests) >= 30 and snapshot(root) == before
    session = root / "p01" / "s1"
    steps, episodes = pd.read_parquet(session / rundir.STEPS), pd.read_parquet(session / rundir.EPISODES)
    broken = steps[steps.game == 0]
    assert len(broken) == acked and broken.interrupted.all()  # every acknowledged step is kept
    assert episodes.outcome.tolist()[0] == "interrupted" and not episodes.interrupted[1:].any()
    assert len(episodes) == 3 and (episodes.length[1:] == steps[steps.game > 0].groupby("game").size().values).all()


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_a_reloaded_page_goes_on_at_the_next_episode_after_a_crash(tmp_path):
    """kill -9 mid-episode, a restart on the same port (the page's origin, which keeps its
    session), a reload: the page plays the next episode and the broken one is interrupted."""
    from playwright.sync_api import sync_playwright

    root = tmp_path / "play"
    overrides = [f"play.root={root}", "play.practice=0", "play.episodes=2", f"play.port={free_port()}"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 900, "height": 900})
        with serving(overrides, tmp_path) as (url, proc):
            page.goto(url + "/")
            page.click("#agree")
            page.fill("#participant", "p01")
            page.click("#begin")
            page.wait_for_selector("#play.on")
            for step in (1, 2):  # B stands on its start cell: the episode goes on
                page.keyboard.press(" ")
                page.wait_for_function(
                    "(s) => document.getElementById('hud').textContent.includes(`step ${s} of`)", arg=step
                )
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        with serving(overrides, tmp_path) as (url, _):
            page.reload()
            page.wait_for_function("document.getElementById('hud').textContent.startsWith('Episode 2 of 2 · step 0')")
            while "Episode over" not in page.text_content("#message"):
                page.keyboard.press("ArrowLeft")
                page.wait_for_timeout(20)
            page.keyboard.press("Enter")
            page.wait_for_selector("#closing.on")
        browser.close()
    episodes = pd.read_parquet(root / "p01" / "s1" / rundir.EPISODES)
    assert episodes.outcome.tolist()[0] == "interrupted" and episodes.length.tolist()[0] == 2
    assert not episodes.interrupted.tolist()[1]
