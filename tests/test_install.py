"""The package as pip installs it: the wheel lists every folder of the source tree, and built,
installed into a fresh virtual environment and run from an empty directory, it trains."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cogmodel import rundir

ROOT = Path(__file__).resolve().parent.parent
# The source tree's folders and the packages the wheel makes of them (pyproject.toml's package-dir).
MAPPED = {"conf": "cogmodel.conf", "sweeps": "cogmodel.sweeps"}


def _setuptools_config() -> dict:
    tomllib = pytest.importorskip("tomllib")  # the standard library's from Python 3.11
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _tree_packages() -> set[str]:
    """Every folder the wheel must hold (one of code, configs or the play page: .py, .yaml, .html or .js files), named as an
    import under its name in the wheel."""
    names = set()
    for top in ("cogmodel", "analysis", "conf", "sweeps"):
        for folder in [ROOT / top, *(ROOT / top).rglob("*")]:
            if folder.is_dir() and any(p.suffix in (".py", ".yaml", ".html", ".js") for p in folder.iterdir()):
                parts = folder.relative_to(ROOT).parts
                names.add(".".join([MAPPED.get(parts[0], parts[0]), *parts[1:]]))
    return names


def test_the_wheel_lists_every_folder_of_the_tree():
    setuptools = _setuptools_config()
    assert setuptools["package-dir"] == {name: folder for folder, name in MAPPED.items()}
    assert set(setuptools["packages"]) == _tree_packages(), (
        "pyproject.toml's [tool.setuptools] packages must name every folder of cogmodel/, analysis/, conf/ "
        "and sweeps/ (conf/ as cogmodel.conf, sweeps/ as cogmodel.sweeps)"
    )


@pytest.mark.slow  # the wheel and every dependency into a new environment: 2-5 minutes, most of it pip
def test_the_wheel_installs_and_trains_from_any_directory(tmp_path):
    wheels, venv, work = tmp_path / "wheels", tmp_path / "venv", tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(wheels), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert build.returncode == 0, build.stderr
    (wheel,) = wheels.glob("cogmodel-*.whl")
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    install = subprocess.run(
        [str(venv / "bin" / "pip"), "install", "--quiet", "-c", str(ROOT / "constraints.txt"), str(wheel)],
        capture_output=True,
        text=True,
        timeout=1200,
        env=env,
    )
    assert install.returncode == 0, install.stderr

    where = subprocess.run(
        [
            str(venv / "bin" / "python"),
            "-c",
            "import cogmodel, cogmodel.sweeps; from cogmodel.config import CONF_DIR; "
            "from cogmodel.play.server import STATIC, static_text; [static_text(n) for n, _ in STATIC.values()]; "
            "static_text('consent.html'); print(cogmodel.__file__); print(CONF_DIR)",
        ],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=True,
    )
    for line in where.stdout.split():
        assert Path(line).is_relative_to(venv) and not Path(line).is_relative_to(ROOT), where.stdout

    done = subprocess.run(
        [str(venv / "bin" / "cogmodel-train"), "experiment=smoke", "train.progress=false"],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    (run,) = (work / "runs" / "train").iterdir()
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["env_steps"] == 4096 and json.loads((run / rundir.SUMMARY).read_text()) == summary
    assert all((run / name).is_file() for name in (rundir.CONFIG, rundir.MODEL, rundir.METRICS, rundir.EVAL))

    # The other apps, each at a small size, from the same directory: their configs and the named
    # sweeps and fits come from the installed package.
    bin_ = venv / "bin"
    for command, made, printed in (
        ([bin_ / "python", "-m", "analysis", "runs", "--out", "figures", "--episodes", "8"], "figures/film.gif", ""),
        (
            [bin_ / "cogmodel-baselines", "episodes=16", "num_envs=4", "hydra.run.dir=baselines"],
            f"baselines/{rundir.BASELINES}",
            "oracle",
        ),
        ([bin_ / "cogmodel-fit", "+fit=recipe", "--cfg", "job"], None, "name: recipe"),
        ([bin_ / "cogmodel-train", "+sweep=gap", "--cfg", "hydra"], None, "+point: default,sharp_fast"),
    ):
        done = subprocess.run([str(c) for c in command], cwd=work, capture_output=True, text=True, timeout=600, env=env)
        assert done.returncode == 0 and printed in done.stdout, (command, done.stdout + done.stderr)
        assert made is None or (work / made).is_file(), (command, made)
