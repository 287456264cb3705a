"""The one schema every method answers in: best.json's point and intervals and the recovery
table, written by either method and read back, files written before these keys and columns too."""

from __future__ import annotations

import io
import json
import math

import pandas as pd
import pytest

from cogmodel.infer.answer import (
    BEST_KEYS,
    RECOVERY_COLUMNS,
    normalised_recovery,
    read_best,
    read_recovery_table,
    recovery_rows,
    recovery_table,
)
from cogmodel.infer.box import Dimension

SPACE = {"cog.rho_ocular": Dimension(0.0, 0.1, False, False), "cog.fixation_ms": Dimension(100.0, 400.0, False, False)}

# Files as a fit's and an inference's recovery wrote them before their tables were one.
OLD_FIT_RECOVERY = """truth,source,parameter,true,recovered,interval_low,interval_high,covered,error,relative_error,range_error,interval_width,discrepancy
truths/00,agent,cog.rho_ocular,0.06,0.05,0.0,0.1,True,-0.01,-0.16666666666666666,-0.1,1.0,0.12
specialists/00,runs/train/s,cog.rho_ocular,0.05,0.07,,,,0.02,0.4,0.2,,0.3
"""
OLD_ONE_TRUTH = """parameter,true,recovered,interval_low,interval_high,covered,error,relative_error,range_low,range_high
cog.rho_ocular,0.05,0.055,0.0,0.1,True,0.005,0.1,0.0,0.1
cog.fixation_ms,250,300.0,,,,50.0,0.2,100.0,400.0
"""
OLD_INFER_RECOVERY = """truth,source,parameter,true,distance,method,estimate,low,high,covered,width,range_error
truths/00,agent,cog.rho_ocular,0.06,43.0,fit,0.05,0.0,0.1,True,1.0,0.1
truths/00,agent,cog.rho_ocular,0.06,43.0,infer,0.08,0.02,0.1,True,0.8,0.2
"""


def test_both_methods_rows_hold_the_same_columns_and_arithmetic():
    fit = recovery_rows(
        "truths/00", "agent", "fit", SPACE, {"cog.rho_ocular": 0.06, "cog.fixation_ms": 200.0},
        {"cog.rho_ocular": 0.05, "cog.fixation_ms": 250.0}, {"cog.rho_ocular": [0.0, 0.1]}, discrepancy=0.1,
    )  # fmt: skip
    infer = recovery_rows(
        "truths/00", "agent", "infer", SPACE, {"cog.rho_ocular": 0.06, "cog.fixation_ms": 200.0},
        {"cog.rho_ocular": 0.07, "cog.fixation_ms": 190.0},
        {"cog.rho_ocular": [0.03, 0.09], "cog.fixation_ms": [150.0, 260.0]}, distance=4.0,
    )  # fmt: skip
    for rows, extra in ((fit, "discrepancy"), (infer, "distance")):
        assert list(recovery_table(rows).columns) == [*RECOVERY_COLUMNS, extra]
    ocular = fit[0]
    assert ocular["covered"] is True and ocular["error"] == pytest.approx(-0.01)
    assert ocular["range_error"] == pytest.approx(-0.1) and ocular["interval_width"] == pytest.approx(1.0)
    # No interval for a key: no coverage, NaN bounds and width.
    assert fit[1]["covered"] is None and math.isnan(fit[1]["interval_low"]) and math.isnan(fit[1]["interval_width"])
    assert infer[1]["covered"] is True and infer[1]["interval_width"] == pytest.approx(110.0 / 300.0)
    assert list(recovery_table([]).columns) == list(RECOVERY_COLUMNS)


@pytest.mark.parametrize("old", [OLD_FIT_RECOVERY, OLD_ONE_TRUTH, OLD_INFER_RECOVERY])
def test_a_recovery_table_written_before_reads_in_the_one_schema(old, tmp_path):
    path = tmp_path / "recovery.csv"
    path.write_text(old)
    table = read_recovery_table(path)
    assert list(table.columns[: len(RECOVERY_COLUMNS)]) == list(RECOVERY_COLUMNS)
    raw = pd.read_csv(io.StringIO(old))
    estimate = raw["estimate"] if "estimate" in raw else raw["recovered"]
    assert table["recovered"].tolist() == estimate.tolist() and table["true"].tolist() == raw["true"].tolist()
    assert table["error"].to_numpy() == pytest.approx((estimate - raw["true"]).to_numpy())
    if old is OLD_ONE_TRUTH:  # one truth: its own directory; the range from the file's own bounds
        assert set(table["truth"]) == {"."} and set(table["method"]) == {"fit"}
        assert table["range_error"].tolist() == pytest.approx([0.05, 50.0 / 300.0])
        assert table["interval_width"].iloc[0] == pytest.approx(1.0) and math.isnan(table["interval_width"].iloc[1])
    if old is OLD_INFER_RECOVERY:  # the older names, and the error's sign on the range error
        assert table["method"].tolist() == ["fit", "infer"] and table["interval_low"].tolist() == [0.0, 0.02]
        assert table["range_error"].tolist() == [-0.1, 0.2] and table["interval_width"].tolist() == [1.0, 0.8]
        assert table["distance"].tolist() == [43.0, 43.0]
    if old is OLD_FIT_RECOVERY:
        assert set(table["method"]) == {"fit"} and table["discrepancy"].tolist() == [0.12, 0.3]
    # Read again, the table is unchanged.
    pd.testing.assert_frame_equal(normalised_recovery(table.copy()), table)


OLD_FIT_BEST = {
    "study": "amortized",
    "objective": "discrepancy",
    "direction": "minimize",
    "trials": {"COMPLETE": 5},
    "best": {
        "number": 1,
        "discrepancy": 0.13,
        "params": {"cog.rho_ocular": 0.054},
        "overrides": ["cog.rho_ocular=0.054"],
        "interval": {"cog.rho_ocular": [0.0, 0.1]},
    },
    "bootstrap": {"resamples": 40, "level": 0.95, "model": True},
}
OLD_POSTERIOR_BEST = {
    "target": "t.parquet",
    "level": 0.9,
    "episodes": 60,
    "params": {
        "cog.rho_ocular": {"median": 0.05, "mean": 0.049, "interval": [0.01, 0.09], "width": 0.8, "prior": [0.0, 0.1]}
    },
    "wall_s": 0.1,
}


@pytest.mark.parametrize(
    "old, want",
    [
        (OLD_FIT_BEST, {"method": "fit", "level": 0.95, "point": {"cog.rho_ocular": 0.054}}),
        (
            {**OLD_FIT_BEST, "best": {**OLD_FIT_BEST["best"], "interval": None}, "bootstrap": {"resamples": 0}},
            {"method": "fit", "level": None, "intervals": None},
        ),
        ({**OLD_FIT_BEST, "best": None}, {"method": "fit", "point": None, "intervals": None}),
        (OLD_POSTERIOR_BEST, {"method": "infer", "level": 0.9, "point": {"cog.rho_ocular": 0.05}}),
    ],
)
def test_a_best_json_written_before_reads_as_its_method_s_answer(old, want, tmp_path):
    path = tmp_path / "best.json"
    path.write_text(json.dumps(old))
    answer = read_best(path)
    assert set(answer) == set(BEST_KEYS)
    assert {k: answer[k] for k in want} == want
    if old is OLD_POSTERIOR_BEST or old is OLD_FIT_BEST:
        assert answer["intervals"] == {"cog.rho_ocular": [0.01, 0.09] if old is OLD_POSTERIOR_BEST else [0.0, 0.1]}
    # A file with the keys is read as written.
    path.write_text(json.dumps({**old, **answer}))
    assert read_best(path) == answer
