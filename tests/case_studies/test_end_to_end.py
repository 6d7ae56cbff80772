"""Fast end-to-end versions of the paper's case studies (fewer positives, small budgets).

Each runs the shipped system (controller extern, data generator) through ``stlc check`` in
process, then monitors the training positives the check wrote against the ``assume`` it wrote
(``stlc monitor``): every positive used must satisfy the emitted bound.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.case_studies.conftest import SPMD, run_cli, variant

LANE_FALSIFIER = (
    "cross_entropy(budget = 20, control_points = 5, interpolation = piecewise_constant)"
)


def monitor_positives(out: Path, check: str, capsys: pytest.CaptureFixture[str]) -> float:
    """``stlc monitor`` of ``positives.csv`` against the emitted assume: its robustness."""
    code, report = run_cli(
        ["monitor", str(out / f"{check}.assume.stl"), "--trace", str(out / "positives.csv")],
        capsys,
    )
    assert code == 0, report
    (result,) = report["results"]
    assert result["satisfied"] is True
    return float(result["robustness"])


def learned(report: dict) -> None:
    """A verified check that had to learn: the first falsification succeeded, the last not."""
    its = report["iterations"]
    assert report["verdict"] == "verified"
    assert its[0]["falsified"] is True and its[-1]["falsified"] is False
    assert report["final_falsification"]["simulations"] == report["final_falsification"]["budget"]
    assert report["negatives"] > 0
    paper = report["certificates"]["paper"]
    assert 0.0 < paper["eps"] < 1.0


def test_robots_fast(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = variant(
        "robots.stl",
        tmp_path,
        {"falsifier": "cross_entropy(budget = 200, control_points = 10)", "iterations": "8"},
        "  positives 4000",
    )
    code, report = run_cli(["check", str(spec), "--out", str(tmp_path / "out")], capsys)
    assert code == 0
    learned(report)
    assert report["positives"] == 3600  # 4000 minus the 10 % hold-out
    assert abs(report["kappa"]) <= 1.1
    assert monitor_positives(tmp_path / "out", "connected", capsys) >= 0.0


def lane_change_fast(tmp_path: Path, capsys: pytest.CaptureFixture[str], data: str) -> dict:
    spec = variant(
        "lane_change.stl",
        tmp_path,
        {"falsifier": LANE_FALSIFIER, "iterations": "6"},
        f"  positives 1000{data}",
    )
    code, report = run_cli(["check", str(spec), "--out", str(tmp_path / "out")], capsys)
    assert code == 0
    learned(report)
    assert monitor_positives(tmp_path / "out", "safe_lane_change", capsys) >= 0.0
    return report


def test_lane_change_fast_synthetic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A fresh install's data: the synthetic generator and the braking anchors."""
    lane_change_fast(tmp_path, capsys, "")


@pytest.mark.skipif(not SPMD.exists(), reason="the real SPMD data is not in ../shared/data")
def test_lane_change_fast_real_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lane_change_fast(tmp_path, capsys, f'\n  data "{SPMD}"')


def test_ablation_is_unsafe_with_a_collision(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The learned-bound loop on the MPC without collision avoidance ends unsafe: a collision
    in which the human never does more than brake at a2 in [-8, -4], the set the bound admits
    everywhere (`admits`), so no bound can blame the human."""
    spec = variant(
        "lane_change_ablation.stl",
        tmp_path,
        {"falsifier": LANE_FALSIFIER.replace("20", "40")},
        "  positives 1000",
    )
    code, report = run_cli(["check", str(spec), "--out", str(tmp_path / "out")], capsys)
    assert (code, report["verdict"]) == (1, "unsafe")
    assert "`admits` set a2 in [-8.0, -4.0]" in report["unsafe_because"]
    assert report["iterations"][0]["falsified"] is True
    trace = np.genfromtxt(report["files"]["counterexample"]["csv"], delimiter=",", names=True)
    collided = (np.abs(trace["dX"]) <= 3.5) & (np.abs(trace["Y"]) <= 3.0)
    assert collided.any()
    first = int(np.argmax(collided))
    assert np.all(trace["a2"][: first + 1] <= -4.0)  # only braking, up to the collision
    assert np.all(trace["a2"] >= -8.0)
    # the emitted bound keeps the admitted set: monitored on the positives it holds, and its
    # text scores max(h, robustness of `a2 in [-8, -4]`) exactly
    assert report["assume_check"]["max_deviation_from_bound"] < 1e-9
    assert monitor_positives(tmp_path / "out", "safe_lane_change", capsys) >= 0.0
