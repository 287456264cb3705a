"""The package's layers: each imports only from below, and the bottom one loads neither torch
nor Gymnasium (so config checks, sweep files and run-directory names stay light)."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Bottom to top; a module may import its own layer and those before it.
LAYERS = [
    (
        "cogmodel",
        "cogmodel.schema",
        "cogmodel.prior",
        "cogmodel.config",
        "cogmodel.settings",
        "cogmodel.migrate",
        "cogmodel.groups",
        "cogmodel.checked",
        "cogmodel.rundir",
    ),
    ("cogmodel.env", "cogmodel.vision", "cogmodel.episodes", "cogmodel.references"),
    ("cogmodel.agent", "cogmodel.memory"),
    ("cogmodel.train",),
    ("cogmodel.evaluate",),
    # What every method shares: the prior's box, the target, the simulator, the summaries and the answer's schema.
    (
        "cogmodel.infer.box",
        "cogmodel.infer.target",
        "cogmodel.infer.simulator",
        "cogmodel.infer.summaries",
        "cogmodel.infer.features",
        "cogmodel.infer.answer",
    ),
    # The methods (fit, infer's estimators) on that layer, and what reads their results.
    ("cogmodel.fit", "cogmodel.infer", "analysis", "cogmodel.play", "cogmodel.ingest", "cogmodel.baselines_check"),
    ("cogmodel.ledger",),  # keeps agents with their evaluation, read as inference reads targets
    ("cogmodel.callback", "cogmodel.baselines"),
]


def _layer(module: str) -> int:
    if module.endswith("__main__"):  # an app's entry sits in the top layer, with the callback that runs its check
        return len(LAYERS) - 1
    best = max(
        ((i, p) for i, layer in enumerate(LAYERS) for p in layer if module == p or module.startswith(p + ".")),
        key=lambda x: len(x[1]),
    )
    return best[0]


def _modules():
    for path in sorted([*(ROOT / "cogmodel").rglob("*.py"), *(ROOT / "analysis").rglob("*.py")]):
        parts = path.relative_to(ROOT).with_suffix("").parts
        yield ".".join(parts[:-1] if parts[-1] == "__init__" else parts), path


def test_every_module_imports_only_from_its_layer_or_below_and_no_app_is_imported():
    wrong = []
    for module, path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [node.module]
                if isinstance(node, ast.ImportFrom) and node.module
                else [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else []
            )
            for name in names:
                if not name.startswith(("cogmodel", "analysis")):
                    continue
                if name.endswith("__main__") or name == "cogmodel.baselines" and module != name:
                    wrong.append(f"{module} imports the app {name}")
                elif module != "cogmodel" and _layer(name) > _layer(module):
                    wrong.append(f"{module} (layer {_layer(module)}) imports {name} (layer {_layer(name)})")
    assert not wrong, wrong


def test_the_config_layer_loads_neither_torch_nor_gymnasium_and_gymnasium_still_finds_the_env():
    code = (
        "import sys, cogmodel.schema, cogmodel.config, cogmodel.prior, cogmodel.settings, cogmodel.migrate, "
        "cogmodel.groups, cogmodel.checked, cogmodel.rundir; print('torch' in sys.modules, 'gymnasium' in sys.modules); "
        "import gymnasium as gym; print('cogmodel/StagHunt-v0' in gym.registry, 'torch' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False", "True", "False"]  # registered by name, nothing built yet
