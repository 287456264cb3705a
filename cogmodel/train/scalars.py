"""A training run's TensorBoard scalars, beside its Parquet tables (``train.tensorboard``).

The tables (``metrics.parquet``, ``eval.parquet``) stay the source for the analysis; these event
files are for watching runs and comparing a sweep's jobs with ``tensorboard --logdir <dir>``,
where every run directory below ``<dir>`` is one run. Tags are the names RL users look for,
CleanRL's where it has one (``charts/episodic_return``, ``charts/SPS``, ``losses/approx_kl``,
``losses/clipfrac``...), and the step is env steps, CleanRL's ``global_step``.

An update's row is one event (every scalar of it in one summary, about 0.2 ms, against about
1 ms for one ``add_scalar`` per column); the files are flushed with every checkpoint (and every
120 s in between), so after a crash they hold at least what the checkpoint holds. A resumed run
opens a new event file that starts by purging the steps after its checkpoint, so TensorBoard
shows the crashed attempt's later updates once, as the resumed run logs them again.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any

from cogmodel import rundir
from cogmodel.env.engine import OUTCOMES

TB_DIR = rundir.TENSORBOARD  # inside the run directory
STEP = "env_steps"  # the x axis of every scalar
NOT_SCALARS = ("update", STEP, "policy")  # a row's counters and labels, not plotted
EVAL_NOT_SCALARS = (*NOT_SCALARS, "episodes")  # an evaluation's episode count is its setting
# metrics.parquet column -> tag; a column not named here is written as charts/<column>.
TAGS = {
    "wall_s": "charts/wall_s",
    "sps": "charts/SPS",
    "episodes": "charts/episodes",
    "episodic_return": "charts/episodic_return",
    "return_100": "charts/episodic_return_100",
    "episode_length": "charts/episodic_length",
    "learning_rate": "charts/learning_rate",
    "gaze_ent_coef": "charts/gaze_ent_coef",
    "intent_accuracy": "charts/intent_accuracy",
    **{f"rate_{name}": f"outcomes/{name}" for name in OUTCOMES[1:]},
    "policy_loss": "losses/policy_loss",
    "value_loss": "losses/value_loss",
    "entropy": "losses/entropy",
    "intent_loss": "losses/intent_loss",
    "approx_kl": "losses/approx_kl",
    "clip_fraction": "losses/clipfrac",
    "grad_norm": "losses/grad_norm",
    "explained_variance": "losses/explained_variance",
    "saccade_rate": "gaze/saccade_rate",
    "saccade_amplitude_deg": "gaze/saccade_amplitude_deg",
}
# Pending events before a write waits for the writer thread: more than a few updates' rows, so
# the training loop never waits on the disk.
MAX_QUEUE = 1000
FLUSH_S = 120  # the writer thread's own flush interval, s


def tag(column: str) -> str:
    """The TensorBoard tag of a ``metrics.parquet`` column."""
    return TAGS.get(column, f"charts/{column}")


def eval_tag(policy: str, column: str) -> str:
    """The tag of an ``eval.parquet`` column for one policy mode, e.g. ``eval/sampled/mean_return``."""
    return f"eval/{policy}/{column}"


class Scalars:
    """TensorBoard event files in ``run_dir/tb``, going on from ``env_steps`` (0 for a fresh run,
    the checkpoint's for a resumed one: whatever an earlier attempt wrote after it is purged).
    Not ``enabled`` (``train.tensorboard=false``), every method does nothing and nothing is written."""

    def __init__(self, run_dir: Path, env_steps: int, enabled: bool = True):
        self.writer = None
        if not enabled:
            return
        # Imported here: tensorboard takes seconds to import, and only a run that writes needs it.
        from tensorboard.compat.proto.summary_pb2 import Summary
        from torch.utils.tensorboard import SummaryWriter

        self._summary = Summary
        self.writer = SummaryWriter(
            str(run_dir / TB_DIR), purge_step=env_steps + 1, max_queue=MAX_QUEUE, flush_secs=FLUSH_S
        )

    def _write(self, row: dict[str, Any], name, skip: tuple[str, ...]) -> None:
        if self.writer is None:
            return
        # NaN (an update in which no episode ended) is left out, as CleanRL logs a return only
        # when an episode ends, rather than drawn as a gap.
        values = [
            self._summary.Value(tag=name(column), simple_value=float(value))
            for column, value in row.items()
            if column not in skip
            and isinstance(value, numbers.Real)
            and not isinstance(value, bool)
            and math.isfinite(value)
        ]
        # add_scalar's summary (a 32-bit simple_value), all of the row's scalars in one event
        self.writer.file_writer.add_summary(self._summary(value=values), int(row[STEP]))

    def update(self, row: dict[str, Any]) -> None:
        """One update's row of ``metrics.parquet``."""
        self._write(row, tag, NOT_SCALARS)

    def evaluation(self, rows: list[dict[str, Any]]) -> None:
        """One evaluation's rows of ``eval.parquet`` (one per policy mode)."""
        for row in rows:
            self._write(row, lambda column, policy=row["policy"]: eval_tag(policy, column), EVAL_NOT_SCALARS)

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
