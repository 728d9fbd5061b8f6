# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""flexarm plot on synthetic bags: three PNGs and summary.json with independently computed figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from flexarm_tools import plot
from tools_testlib import design_run, write_run_bag

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run():
    return design_run(n=2000, k_impact=1000, k_detect=1003)


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory: pytest.TempPathFactory, run) -> Path:
    return write_run_bag(tmp_path_factory.mktemp("plot") / "sim", run)


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_plot_bag_writes_figures_and_summary(sim_bag: Path, run, tmp_path: Path) -> None:
    out = tmp_path / "plots"
    assert plot.main([str(sim_bag), "--out", str(out)]) == 0
    for name in ("fig5_tracking.png", "fig6_detection.png", "fig7_suspend.png"):
        w, h = _png_size(out / name)
        assert w > 400 and h > 400, name
        assert (out / name).stat().st_size > 20_000, name
    s = json.loads((out / "summary.json").read_text())

    # independent computation from the designed arrays
    t = run.t_ns / 1e9
    phase = t < t[run.k_detect]
    err = np.hypot(*(run.gt_tip[phase] - run.ref[phase]).T)
    assert s["tip_source"] == "ground_truth"
    assert s["samples"] == 2000
    assert s["duration_s"] == pytest.approx(1.999)
    tr = s["tracking"]
    assert tr["reference_source"] == "reference"
    assert tr["samples"] == run.k_detect
    assert tr["rms_m"] == pytest.approx(math.sqrt(np.mean(err**2)), rel=1e-9)
    assert tr["max_m"] == pytest.approx(err.max(), rel=1e-9)
    assert tr["final_m"] == pytest.approx(err[-1], rel=1e-9)
    assert tr["end_time_s"] == pytest.approx(t[run.k_detect - 1])

    ev = s["first_collision_event"]
    assert s["collision_events"] == 1
    assert ev["time_s"] == pytest.approx(1.003) and ev["method"] == "paper" and ev["link"] == 1
    assert ev["statistic"] == pytest.approx(1e-5) and ev["threshold"] == pytest.approx(1e-7)
    assert ev["position_m"] is None
    assert s["ground_truth_collision_time_s"] == pytest.approx(1.0)
    assert s["detection_delay_s"] == pytest.approx(0.003)

    # the ground-truth impact: the designed tip at k_impact is the hold point + a 10 mm wobble
    true_tip = run.gt_tip[run.k_impact]
    assert s["impact"] == {
        "time_s": pytest.approx(1.0),
        "kind": "impulse",
        "tip_m": pytest.approx(list(true_tip)),
        "contact_force_N": 0.0,
    }
    assert s["contact"] is None

    hold = s["hold"]
    assert hold["hold_position_m"] == pytest.approx(list(run.hold))
    after = t >= 1.003 + 0.5 - 1e-12
    dist = np.hypot(*(run.gt_tip[after] - true_tip).T)
    dist_hp = np.hypot(*(run.gt_tip[after] - run.hold).T)
    assert hold["samples"] == int(after.sum())
    assert hold["reference_point"] == "ground_truth_impact"
    assert hold["max_error_m"] == pytest.approx(dist.max(), rel=1e-9)
    assert hold["final_error_m"] == pytest.approx(dist[-1], rel=1e-9)
    assert hold["hold_point_max_error_m"] == pytest.approx(dist_hp.max(), rel=1e-9)
    assert hold["hold_point_final_error_m"] == pytest.approx(dist_hp[-1], rel=1e-9)
    assert hold["hold_point_offset_m"] == pytest.approx(0.01, rel=1e-9)

    # the bag's ArmState has the range fields (all 0 here), its ControllerStatus no reaction
    assert s["range"]["deflection_ratio_peak"] == [0.0, 0.0] and s["range"]["warnings"] == []
    assert s["controller"]["reaction"] is None and s["controller"]["stopped_time_s"] is None
    assert [m["mode"] for m in s["controller"]["modes"]] == ["TRACKING", "SUSPENDED"]
    assert s["controller"]["modes"][1]["time_s"] == pytest.approx(1.003)
    json.dumps(s, allow_nan=False)  # strict JSON: no NaN anywhere

    assert s["peak_torque_Nm"] == pytest.approx(np.abs(run.torque).max(axis=0).tolist())
    assert s["peak_torque_source"] == "torque_command"
    assert s["estimation_tip_error"]["rms_m"] == pytest.approx(1e-4 * math.sqrt(2), rel=1e-6)
    assert s["residual_r_max"] == pytest.approx(1e-5)
    assert s["thresholds"]["epsilon"] == pytest.approx(1e-7)
    assert s["thresholds"]["epsilon_source"] == "state_estimate.threshold"
    assert s["thresholds"]["nis"] == pytest.approx(36.09, abs=1e-2)  # chi2(4) quantile at 1 - 1/3.6e6
    assert s["counts"]["strain"] == 2000 and s["counts"]["collision"] == 1 and s["counts"]["clock"] == 2000
    assert plot.summarize(sim_bag) == s  # the launcher passes the bag path


def test_hardware_bag_uses_estimate_and_line(tmp_path: Path, run) -> None:
    bag_path = write_run_bag(tmp_path / "hw", run, ground_truth=False, reference=False, collision=False)
    paths = plot.plot_bag(bag_path, tmp_path / "out", line_d=0.5)
    assert set(paths) == {"fig5", "fig6", "fig7", "summary"}
    for key in ("fig5", "fig6", "fig7"):
        _png_size(paths[key])
    s = json.loads(paths["summary"].read_text())
    assert s["tip_source"] == "state_estimate"
    assert s["tracking"]["reference_source"] == "line"
    err = np.abs(run.est_tip[:, 0] + run.est_tip[:, 1] - 0.5) / math.sqrt(2)
    assert s["tracking"]["samples"] == 2000
    assert s["tracking"]["rms_m"] == pytest.approx(math.sqrt(np.mean(err**2)), rel=1e-9)
    assert s["tracking"]["max_m"] == pytest.approx(err.max(), rel=1e-9)
    assert s["first_collision_event"] is None and s["hold"] is None
    assert s["ground_truth_collision_time_s"] is None and s["detection_delay_s"] is None
    assert s["estimation_tip_error"] is None


def test_pure_maths() -> None:
    assert plot.chi2_4_quantile(1 - math.exp(-1) * 2) == pytest.approx(2.0, abs=1e-9)  # CDF(2) = 1 - 2/e
    t = np.array([0, 1, 2, 3], dtype=np.int64)
    tip = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    src, et, err = plot.tracking_error(t, tip, np.array([1, 3]), np.array([[1.0, 1.0], [0.0, 0.0]]))
    assert src == "reference" and et.tolist() == [1, 3] and err.tolist() == pytest.approx([1.0, 3.0])
    src, _, err = plot.tracking_error(t, tip, np.zeros(0, dtype=np.int64), np.zeros((0, 2)), line_d=1.0)
    assert src == "line" and err.tolist() == pytest.approx([abs(x - 1) / math.sqrt(2) for x in range(4)])
    assert plot.tip_at(t, tip, 2).tolist() == [2.0, 0.0]
    assert plot.tip_at(t, tip, 10).tolist() == [3.0, 0.0]
    assert plot.time_origin(plot.RunData(start_ns=5)) == 0
    assert plot.time_origin(plot.RunData(start_ns=1_700_000_000 * 10**9)) == 1_700_000_000 * 10**9


def test_empty_run_still_plots(tmp_path: Path) -> None:
    paths = plot.plot_run(plot.RunData(), tmp_path)
    s = json.loads(paths["summary"].read_text())
    assert s["samples"] == 0 and s["tracking"]["rms_m"] is None and s["peak_torque_Nm"] is None
    for key in ("fig5", "fig6", "fig7"):
        _png_size(paths[key])


def test_figure7_marks_true_collision_detection_and_suspend_points(tmp_path: Path) -> None:
    """The true tip at the impact (red x), the tip at detection and the hold point, all in the zoom."""
    n = 200
    t_ns = np.arange(n, dtype=np.int64) * 1_000_000
    tip = np.stack([0.3 + 1e-4 * np.arange(n), np.full(n, 0.2)], axis=1)
    hold = np.full((n, 2), np.nan)
    hold[103:] = [0.312, 0.195]  # deliberately off the true impact point (0.31, 0.2)
    run = plot.RunData(
        start_ns=0,
        end_ns=int(t_ns[-1]),
        gt_t=t_ns,
        gt_tip=tip,
        gt_collision=np.arange(n) == 100,
        gt_contact=np.zeros(n),
        events=[plot.CollisionEventData(int(t_ns[103]), "paper", 1e-5, 1e-7, 1)],
        status_t=t_ns,
        status_mode=["TRACKING"] * 103 + ["SUSPENDED"] * (n - 103),
        status_hold=hold,
    )
    fig = plot._figure7(run, plot.PAPER_D)
    ax = fig.axes[0]
    by_label = {ln.get_label(): ln for ln in ax.get_lines()}
    true_pt = by_label["collision point (ground truth)"]
    assert (true_pt.get_marker(), true_pt.get_color()) == ("x", "r")
    assert np.allclose(np.ravel(true_pt.get_xydata()), [0.31, 0.2])
    det = by_label["tip at detection (ground_truth)"]
    assert np.allclose(np.ravel(det.get_xydata()), tip[103]) and det.get_marker() != "x"
    sus = by_label["suspend point (hold_position)"]
    assert np.allclose(np.ravel(sus.get_xydata()), [0.312, 0.195]) and sus.get_marker() == "o"
    _, labels = ax.get_legend_handles_labels()
    assert {"collision point (ground truth)", "suspend point (hold_position)"} <= set(labels)
    assert "true impulse at t = 0.100 s" in ax.get_title() and "detected at t = 0.103 s" in ax.get_title()
    (inset,) = ax.child_axes
    (x0, x1), (y0, y1) = inset.get_xlim(), inset.get_ylim()
    for x, y in ([0.31, 0.2], tip[103], [0.312, 0.195]):
        assert x0 < x < x1 and y0 < y < y1
    _png_size(plot.figure7(run, tmp_path / "fig7.png"))
