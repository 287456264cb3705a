// The page's flow: consent, participant id and instructions, practice then recorded episodes,
// the closing screen. One key press is one game step; the pointer is the gaze, sampled at every
// animation frame. The session (id and secret) is kept in localStorage, so a reload goes on.
"use strict";

const KEYS = { ArrowUp: 0, w: 0, W: 0, ArrowDown: 1, s: 1, S: 1, ArrowLeft: 2, a: 2, A: 2,
  ArrowRight: 3, d: 3, D: 3, " ": 4 };
const STORE = "cogmodel.play.session";
const token = new URLSearchParams(location.search).get("token");
const url = (path) => (token ? `${path}?token=${encodeURIComponent(token)}` : path);

const state = { setup: null, sprites: null, session: null, episode: null, step: 0, busy: false, between: false,
  board: null, levels: null, mats: null, pointer: null, samples: [], shownAt: 0, startedAt: 0,
  dirty: true, ret: 0 };

function show(id) {
  for (const s of document.querySelectorAll(".screen")) s.classList.toggle("on", s.id === id);
}

async function api(path, body) {
  const response = await fetch(url(path), body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  const data = await response.json().catch(() => ({ error: `HTTP ${response.status}` }));
  if (!response.ok) { const e = new Error(data.error || `HTTP ${response.status}`); e.status = response.status; throw e; }
  return data;
}

function fault(error) {
  document.getElementById("fault").textContent =
    `The server did not answer (${error.message}). Reload the page when it is back: the session goes on.`;
}

const sessionPath = (action) => `/api/sessions/${state.session.participant}/${state.session.session}/${action}`;
const secretBody = (extra) => ({ secret: state.session.secret, ...extra });

// Pointer position over the board, image px, clipped to the image.
function onPointer(event) {
  const canvas = document.getElementById("board");
  const rect = canvas.getBoundingClientRect();
  const w = state.setup.width * state.setup.cell_px, h = state.setup.height * state.setup.cell_px;
  const x = Math.min(Math.max((event.clientX - rect.left) / rect.width * w, 0), w - 1e-6);
  const y = Math.min(Math.max((event.clientY - rect.top) / rect.height * h, 0), h - 1e-6);
  state.pointer = [x, y];
  state.dirty = true;
}

function toDeg([x, y]) {
  const s = state.setup, w = s.width * s.cell_px, h = s.height * s.cell_px;
  return [(x - w / 2) / s.px_per_deg, (y - h / 2) / s.px_per_deg];
}

function setBoard(board) {
  state.board = board;
  state.levels = Glimpse.levels(state.setup, Glimpse.boardImage(state.setup, state.sprites, board));
  state.dirty = true;
}

function draw() {
  const s = state.setup, w = s.width * s.cell_px, h = s.height * s.cell_px;
  const canvas = document.getElementById("board");
  const pyr = Glimpse.pyramid(s, state.levels, state.mats, state.pointer[0], state.pointer[1]);
  const rgba = Glimpse.toRGBA(Glimpse.asSeen(s, pyr, w, h), w, h);
  canvas.getContext("2d").putImageData(new ImageData(rgba, w, h), 0, 0);
}

function frame() {
  if (state.episode !== null && !state.between && state.levels) {
    state.samples.push([performance.now() - state.startedAt, ...toDeg(state.pointer)]);
    if (state.dirty) { draw(); state.dirty = false; }
  }
  requestAnimationFrame(frame);
}

function hud() {
  const s = state.setup, k = state.episode, practice = k < s.practice;
  const which = practice ? `Practice episode ${k + 1} of ${s.practice}` : `Episode ${k - s.practice + 1} of ${s.episodes}`;
  document.getElementById("hud").textContent = `${which} · step ${state.step} of ${s.max_steps} · return ${state.ret.toFixed(2)}`;
}

async function startEpisode(k) {
  const out = await api(sessionPath("episodes"), secretBody({ episode: k }));
  enterEpisode(k, 0, 0, out.board);
}

function enterEpisode(k, step, ret, board) {
  state.episode = k; state.step = step; state.ret = ret; state.samples = []; state.between = false;
  setBoard(board);
  state.startedAt = state.shownAt = performance.now();
  document.getElementById("message").textContent =
    k === state.setup.practice && k > 0 ? "The recorded episodes begin." : "";
  show("play"); hud();
}

async function next(status) {
  if (status.playing !== null && status.playing !== undefined) {  // reloaded mid-episode: go on
    enterEpisode(status.playing, status.step, status.episode_return, status.board);
    return;
  }
  if (status.finished) {
    localStorage.removeItem(STORE);
    document.getElementById("total").textContent = status.session_return.toFixed(2);
    show("closing");
    return;
  }
  await startEpisode(status.next_episode);
}

async function onKey(event) {
  if (state.episode === null) return;
  if (state.between) {
    if (event.key === "Enter") { event.preventDefault(); state.between = false; next(state.pending).catch(fault); }
    return;
  }
  const move = KEYS[event.key];
  if (move === undefined || event.repeat || state.busy) return;
  event.preventDefault();
  state.busy = true;
  const now = performance.now();
  const body = secretBody({ episode: state.episode, step: state.step, move, gaze_deg: toDeg(state.pointer),
    rt_ms: now - state.shownAt, pointer: state.samples });
  state.samples = [];
  try {
    const out = await api(sessionPath("steps"), body);
    state.step = out.step; state.ret = out.return;
    setBoard(out.board);
    state.shownAt = performance.now();
    hud();
    if (out.done) {
      state.between = true; state.pending = out.state;
      document.getElementById("message").textContent =
        `Episode over (${out.outcome.replace("_", " ")}), return ${out.return.toFixed(2)}. Press Enter for the next.`;
    }
  } catch (error) {
    fault(error);
  } finally {
    state.busy = false;
  }
}

function instructions(s) {
  const r = s.rewards;
  return `<p>You are agent B, who starts in the top right corner; agent A starts in the top left one.
  You see the board only around the pointer: move the mouse to look. The pointer is your gaze.</p>
  <p>Each key press is one step, and A moves at the same time: <kbd>↑</kbd><kbd>↓</kbd><kbd>←</kbd><kbd>→</kbd>
  or <kbd>W</kbd><kbd>S</kbd><kbd>A</kbd><kbd>D</kbd> to move, <kbd>Space</kbd> to stand.</p>
  <p>Reaching the stag together with A pays ${r.stag_together}; reaching it alone pays ${r.stag_alone};
  reaching a plant pays ${r.plant}. Each move costs ${r.move_cost}, and looking costs a little each step
  (more when the gaze jumps far). An episode ends at the stag, at a plant, or after ${s.max_steps} steps.</p>
  <p>${s.practice ? `You play ${s.practice} practice episode(s), then ${s.episodes} recorded ones.`
    : `You play ${s.episodes} recorded episode(s), with no practice.`}</p>`;
}

async function main() {
  state.setup = await api("/api/setup");
  const s = state.setup;
  state.mats = Glimpse.blurs(s);
  state.sprites = Glimpse.sprites(s);
  const canvas = document.getElementById("board");
  canvas.width = s.width * s.cell_px; canvas.height = s.height * s.cell_px;
  state.pointer = [canvas.width / 2, canvas.height / 2];  // the first fixation: the image centre
  document.addEventListener("pointermove", onPointer);
  document.addEventListener("keydown", (e) => onKey(e).catch(fault));
  requestAnimationFrame(frame);
  document.getElementById("consent-text").innerHTML = s.consent;
  document.getElementById("instructions").innerHTML = instructions(s);
  document.getElementById("begin").textContent = s.begin;  // the server's: no practice, no "Start the practice"
  const stored = JSON.parse(localStorage.getItem(STORE) || "null");
  if (stored) {
    state.session = stored;
    try {
      const status = await api(sessionPath("state"), secretBody({}));
      if (!status.finished) { await next(status); return; }
    } catch (error) {
      if (error.status === undefined) { fault(error); return; }
    }
    localStorage.removeItem(STORE);
    state.session = null;
  }
  show("consent");
  document.getElementById("agree").onclick = () => show("identify");
  document.getElementById("begin").onclick = async () => {
    const participant = document.getElementById("participant").value.trim();
    try {
      const created = await api("/api/sessions", { participant });
      state.session = { participant: created.participant, session: created.session, secret: created.secret };
      localStorage.setItem(STORE, JSON.stringify(state.session));
      await next(created);
    } catch (error) {
      document.getElementById("id-error").textContent = error.message;
    }
  };
}

main().catch(fault);
