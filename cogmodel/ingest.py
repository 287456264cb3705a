"""``python -m cogmodel.ingest csv=<file> [overrides]``: per-step gaze and moves into targets.

A CSV of people's play recorded elsewhere (an eye tracker's fixations mapped to game steps, or
another experiment program) becomes session directories in the play app's layout
(cogmodel/play/session.py), so the fits and the analysis read it as they read the play app's
sessions. Each episode is replayed through the engine on the board seeded ``seed + episode``
(conf/ingest.yaml; the play app's ``play.seed``), and the engine gives every other column.

The CSV has one row per step, with the columns of :data:`REQUIRED`, and optionally those of
:data:`OPTIONAL`. Every problem is refused before anything is written, naming the column, the
row and what is allowed; a session that already exists under ``out`` is refused, never overwritten.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import hydra
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from cogmodel import rundir
from cogmodel.checked import once
from cogmodel.config import CogConfig, EnvConfig, parse
from cogmodel.env.paths import MOVE_NAMES
from cogmodel.evaluate.people import SESSION as SESSION_FILE
from cogmodel.evaluate.runs import identity
from cogmodel.play.record import PARTICIPANT, SESSION_NAME, Episode, person_engine, session_tables
from cogmodel.schema import ConfigError, bad, integer, path, require_top

REQUIRED = {
    "participant": "the participant id: 1 to 32 letters, digits, '_' or '-'",
    "session": "the session's name: s1, s2, ...",
    "episode": "the episode, an integer >= 0: played on the board seeded seed + episode",
    "step": "the step, 0, 1, ... within its episode, every one present",
    "move": f"the move: 0..4 or one of {list(MOVE_NAMES)}",
    "gaze_x_deg": "the gaze when the move was made, degrees right of the image centre",
    "gaze_y_deg": "the same, degrees below the image centre",
}
OPTIONAL = {
    "rt_ms": "the response time, ms (else null)",
    "wall_time_s": "Unix time of the step (else null)",
}


def _where(csv: Path, index: int) -> str:
    return f"{csv}, data row {index + 1}"


def _bad_cell(csv: Path, table: pd.DataFrame, bad: pd.Series, column: str, allowed: str) -> ConfigError:
    """The error of the first row where ``bad``: the file, the row, the column, the value, what is allowed."""
    i = int(bad.idxmax())
    value = table[column][i]
    value = value.item() if hasattr(value, "item") else value  # a NumPy scalar prints as its value
    return ConfigError(f"{_where(csv, i)}: column '{column}' = {value!r} is invalid: allowed {allowed}")


def read_steps(csv: Path) -> pd.DataFrame:
    """The CSV checked: every required column present, each value of the allowed kind, and each
    episode's steps 0, 1, ... in order; moves as integers."""
    try:
        table = pd.read_csv(csv, dtype={"participant": str, "session": str})
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise bad("csv", str(csv), f"a readable CSV file ({type(error).__name__}: {str(error)[:200]})") from None
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise ConfigError(
            f"config key 'csv' = '{csv}' lacks column(s) {missing}: allowed a CSV with "
            + "; ".join(f"{c} ({doc})" for c, doc in REQUIRED.items())
        )
    if table.empty:
        raise bad("csv", str(csv), "a CSV with at least one step")
    for column in ("participant", "session"):
        pattern = PARTICIPANT if column == "participant" else SESSION_NAME
        wrong = ~table[column].astype(str).map(lambda v, p=pattern: p.fullmatch(v) is not None)
        if wrong.any():
            raise _bad_cell(csv, table, wrong, column, REQUIRED[column])
    names = {name: code for code, name in enumerate(MOVE_NAMES)}
    moves = table["move"].map(lambda v: names.get(str(v).strip().lower(), _integer(v)))
    for column, values, lo, hi in (
        ("episode", table["episode"].map(_integer), 0, 2**62),
        ("step", table["step"].map(_integer), 0, 2**62),
        ("move", moves, 0, len(MOVE_NAMES) - 1),
    ):
        wrong = values.isna() | ~values.between(lo, hi)
        if wrong.any():
            raise _bad_cell(csv, table, wrong, column, REQUIRED[column])
        table[column] = values.astype("int64")
    for column in ("gaze_x_deg", "gaze_y_deg", *[c for c in OPTIONAL if c in table.columns]):
        values = pd.to_numeric(table[column], errors="coerce")
        optional = column in OPTIONAL
        wrong = (values.isna() & (~table[column].isna() if optional else True)) | ~values.map(
            lambda v: v != v or math.isfinite(v)
        )
        if wrong.any():
            raise _bad_cell(csv, table, wrong, column, f"a finite number, {(REQUIRED | OPTIONAL)[column]}")
        table[column] = values.astype("float64")
    for key, rows in table.groupby(["participant", "session", "episode"], sort=False):
        steps = rows["step"].to_numpy()
        if list(steps) != list(range(len(steps))):
            i = int(rows.index[next(k for k, s in enumerate(steps) if s != k)])
            raise ConfigError(
                f"{_where(csv, i)}: column 'step' = {table['step'][i]} breaks episode {key[2]} of "
                f"{key[0]}/{key[1]}: allowed its steps 0, 1, 2, ... in order, each once"
            )
    return table


def _integer(value: Any) -> float:
    """An integer-valued cell as a float (NaN for anything else), so a column checks at once."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return math.nan
    return number if math.isfinite(number) and number.is_integer() else math.nan


def replay(
    table: pd.DataFrame, env: EnvConfig, cog: CogConfig, seed: int, csv: Path
) -> dict[tuple[str, str], list[dict]]:
    """Each (participant, session)'s step rows, replayed through the engine. An episode whose
    steps stop before the engine ends it is interrupted; a step after its end is refused."""
    engine = person_engine(env, cog)
    sessions: dict[tuple[str, str], list[dict]] = {}
    for (participant, session, j), rows in table.groupby(["participant", "session", "episode"], sort=True):
        episode = Episode(engine, seed + int(j), int(j))
        out = []
        for i, row in rows.iterrows():
            if episode.done:
                raise ConfigError(
                    f"{_where(csv, int(i))}: column 'step' = {row['step']} is invalid: that step of episode {j} of "
                    f"{participant}/{session} comes after the engine ended the episode at step {episode.t - 1}; "
                    f"allowed the episode's steps (are env, cog and seed the ones it was played at?)"
                )
            record = episode.step(int(row["move"]), float(row["gaze_x_deg"]), float(row["gaze_y_deg"]))
            record.update(
                participant=participant,
                session=session,
                wall_time_s=row.get("wall_time_s", math.nan),
                rt_ms=row.get("rt_ms", math.nan),
            )
            out.append(record)
        for record in out:
            record["interrupted"] = not episode.done
        sessions.setdefault((participant, session), []).extend(out)
    return sessions


def check_ingest(cfg: Any) -> tuple[pd.DataFrame, dict[tuple[str, str], list[dict]]]:
    """conf/ingest.yaml: the game and eyes, ``seed``, the CSV (:func:`read_steps`), every episode
    replayed (:func:`replay`) and ``out`` holding none of its sessions; the CSV's table and the
    replayed sessions."""
    require_top(cfg, ("env", "cog", "csv", "out", "seed"))
    env, cog = parse(cfg)
    seed = integer(cfg, "", "seed", 0)
    csv = Path(path(cfg["csv"], "csv", "a non-empty path: a CSV file of per-step records"))
    out = Path(path(cfg["out"], "out", "a non-empty path: the directory the sessions go to"))
    table = read_steps(csv)
    if int(table["episode"].max()) > 2**63 - 1 - seed:
        raise bad("seed", seed, "an integer with seed + every episode < 2**63")
    check_out(table, out)
    return table, replay(table, env, cog, seed, csv)  # every refusal before the first file


def check_out(table: pd.DataFrame, out: Path) -> None:
    """``out`` holds none of the sessions of ``table`` (never overwritten)."""
    existing = sorted({f"{p}/{s}" for p, s in zip(table.participant, table.session) if (out / p / s).exists()})
    if existing:
        raise ConfigError(
            f"config key 'out' = '{out}' cannot go on: it already holds session(s) {existing}; allowed a place "
            f"without them (never overwritten)"
        )


@hydra.main(config_path="pkg://cogmodel.conf", config_name="ingest", version_base="1.3")
def main(cfg: DictConfig) -> None:
    try:
        # Checked before Hydra wrote anything (cogmodel/callback.py): the CSV's table and its
        # replayed sessions taken, not made again; ``out`` checked again where a multirun job starts.
        _, sessions = once(
            "ingest", cfg, lambda: check_ingest(cfg), lambda checked: check_out(checked[0], Path(cfg.out))
        )
    except ConfigError as error:
        sys.exit(f"{error}\n(refused before any work: nothing was written)")
    _, cog = parse(cfg)
    csv, out, seed = Path(cfg.csv), Path(cfg.out), int(cfg.seed)
    config = OmegaConf.to_container(cfg, resolve=True)
    written = []
    for (participant, session), rows in sessions.items():
        directory = out / participant / session
        directory.mkdir(parents=True)
        saved = {"env": config["env"], "cog": config["cog"], "seed": seed}
        steps, episodes = session_tables(rows, identity(OmegaConf.create(saved), directory), cog.fixation_ms)
        OmegaConf.save(OmegaConf.create(saved), directory / rundir.CONFIG)
        rundir.write_json(
            {"participant": participant, "session": session, "source": str(csv)}, directory / SESSION_FILE
        )
        rundir.write_table(steps, directory / rundir.STEPS)
        rundir.write_table(episodes, directory / rundir.EPISODES)
        written.append(str(directory))
    print(json.dumps({"ingested": written}))


if __name__ == "__main__":
    main()
