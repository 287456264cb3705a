"""OpenMP's wait policy: set to PASSIVE by ``import cogmodel`` before torch loads, so training
threads sleep rather than spin when another process holds a core (docs/decisions.md)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _python(code: str, **env) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    return subprocess.run(
        [sys.executable, "-W", "always", "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**clean, **env},
    )


def test_import_cogmodel_sets_a_passive_wait_policy_before_torch():
    # cogmodel itself loads no torch (tests/test_layers.py), so torch loads here, after the policy is set.
    done = _python(
        "import os, sys, cogmodel; import torch; print(os.environ['OMP_WAIT_POLICY'], 'torch' in sys.modules)"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["PASSIVE", "True"]  # torch was loaded after the policy was set
    assert "RuntimeWarning" not in done.stderr


def test_a_policy_the_user_chose_is_kept():
    done = _python("import os, cogmodel; print(os.environ['OMP_WAIT_POLICY'])", OMP_WAIT_POLICY="ACTIVE")
    assert done.returncode == 0 and done.stdout.strip() == "ACTIVE"


def test_torch_imported_first_gets_a_warning_naming_the_fix():
    done = _python("import os, torch, cogmodel; print(os.environ.get('OMP_WAIT_POLICY'))")
    assert done.returncode == 0 and done.stdout.strip() == "None"
    assert "OMP_WAIT_POLICY=PASSIVE" in done.stderr and "import cogmodel first" in done.stderr


def test_every_app_sets_it():
    for module in ("cogmodel.train", "cogmodel.evaluate", "cogmodel.fit", "cogmodel.baselines", "analysis"):
        done = _python(
            f"import os, importlib; importlib.import_module('{module}'); print(os.environ['OMP_WAIT_POLICY'])"
        )
        assert done.returncode == 0 and done.stdout.strip() == "PASSIVE", (module, done.stderr)
