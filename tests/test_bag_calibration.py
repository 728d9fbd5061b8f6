# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm calibrate BAG ...`` (issue #24, item 4): the campaign's calibration from recorded runs.

The bags are written here, without ROS processes, from the offline runner's lockstep runs (what the
plant measured, the torque it applied, its ground truth), with the contract's message types, the
loop container's CDR encoder and the recorders' bag writer: the same bytes a recording holds.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from flexarm_launch.bag_calibration import CalibrationError, calibrate_bags, poisson_interval, rate_shown
from flexarm_launch.campaign_calibrate import calibration_scenario, load_calibration
from flexarm_launch.campaign_spec import calibration_specs, validate_campaign
from flexarm_launch.scenario import validate

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
NS = "/flexarm"
#: A hardware clock's origin (ns): nothing may assume that stamps start at 0.
HW_ORIGIN_NS = 5 * 10**15


@dataclass
class Recorded:
    """What a recording of one lockstep run holds, per sample k (stamps from 0, dt apart)."""

    dt_ns: int
    y: np.ndarray  # (K+1, 4): strain1, strain2, theta1, theta2 as the plant measured them
    applied: np.ndarray  # (K+1, 2): torque applied over [t_{k-1}, t_k)
    command: np.ndarray  # (K+1, 2): torque command of sample k
    contact_force: np.ndarray
    collision_applied: np.ndarray
    scenario: dict[str, Any]


@contextmanager
def _measuring() -> Iterator[list[np.ndarray]]:
    """Record every y(k) the offline runner's plant measures (what the plant node publishes)."""
    import flexarm_launch.runner as runner

    ys: list[np.ndarray] = []
    orig = runner.build_graph

    def build(sc: Any) -> Any:
        core, est, ctrl, cfg = orig(sc)
        measure = core.plant.measure

        def rec() -> Any:
            y = measure()
            ys.append(np.array(y, dtype=float))
            return y

        core.plant.measure = rec
        return core, est, ctrl, cfg

    runner.build_graph = build
    try:
        yield ys
    finally:
        runner.build_graph = orig


def simulate(sc: Any) -> Recorded:
    """Run a validated lockstep scenario offline and keep what its bag would hold."""
    from flexarm_launch.runner import run_scenario

    with _measuring() as ys:
        run = run_scenario(sc)
    n = len(run.t_ns)
    assert len(ys) == n
    return Recorded(
        int(round(float(sc["dt"]) * 1e9)),
        np.array(ys),
        run.applied.copy(),
        run.torque.copy(),
        run.contact_force.copy(),
        run.collision_applied.copy(),
        dict(sc.data),
    )


def write_bag(
    path: Path,
    rec: Recorded,
    *,
    origin_ns: int = 0,
    spacing_ns: int | None = None,
    event_at: int | None = None,
    contact_at: int | None = None,
    applied_at: int | None = None,
    sensors: bool = True,
    effort: bool = True,
) -> Path:
    """Write ``rec`` as the recorder would (log_time = stamp; per sample strain, potentiometer, ...)."""
    from flexarm_launch.cdr_encoder import encoder
    from flexarm_tools.bagwriter import BagWriter
    from flexarm_tools.contract import CONTRACT_TYPES
    from flexarm_tools.run_metadata import run_metadata
    from sensor_msgs.msg import JointState

    from flexarm_msgs.msg import ArmState, CollisionEvent, Strain, TorqueCommand

    enc = {cls: encoder(cls) for cls in (Strain, JointState, ArmState, TorqueCommand, CollisionEvent)}
    keys = ["strain", "potentiometer"] if sensors else []
    keys += ["ground_truth", "torque_command", "collision"]
    step = rec.dt_ns if spacing_ns is None else spacing_ns
    with BagWriter(path, custom_data=run_metadata(rec.scenario, None)) as w:
        for k in keys:
            w.add_topic(f"{NS}/{k}", CONTRACT_TYPES[k])

        def put(key: str, msg: Any, t: int) -> None:
            if key in keys:
                w.write(f"{NS}/{key}", enc[type(msg)](msg), t, t)

        for k in range(len(rec.y)):
            t = origin_ns + k * step
            sec, nsec = divmod(t, 1_000_000_000)
            s = Strain()
            s.header.stamp.sec, s.header.stamp.nanosec = sec, nsec
            s.strain = [float(x) for x in rec.y[k, :2]]
            put("strain", s, t)
            p = JointState()
            p.header.stamp.sec, p.header.stamp.nanosec = sec, nsec
            p.name = ["joint1", "joint2"]
            p.position = [float(x) for x in rec.y[k, 2:]]
            p.effort = [] if k == 0 or not effort else [float(x) for x in rec.applied[k]]
            put("potentiometer", p, t)
            g = ArmState()
            g.header.stamp.sec, g.header.stamp.nanosec = sec, nsec
            g.applied_torque = [float(x) for x in rec.applied[k]]
            g.contact_force = 2.5 if k == contact_at else float(rec.contact_force[k])
            g.collision_applied = k == applied_at or bool(rec.collision_applied[k])
            put("ground_truth", g, t)
            if k == event_at:
                e = CollisionEvent()
                e.header.stamp.sec, e.header.stamp.nanosec = sec, nsec
                e.method, e.statistic, e.threshold, e.link = "nis", 99.0, 40.0, 1
                e.position, e.impulse = math.nan, math.nan
                put("collision", e, t)
            c = TorqueCommand()
            c.header.stamp.sec, c.header.stamp.nanosec = sec, nsec
            c.torque = [float(x) for x in rec.command[k]]
            put("torque_command", c, t)
    return path


def free_run(seed: int, duration: float = 0.6) -> Recorded:
    """A short collision-free lockstep run of nis_collision (the filter's own model)."""
    from flexarm_launch.node_params import resolve_scenario
    from flexarm_launch.scenario import load

    sc = load(resolve_scenario("nis_collision"), ["collision=null", f"duration={duration}", f"seed={seed}"])
    return simulate(sc)


# --------------------------------------------------------------------------- 1. = the campaign
CAMPAIGN = """
name: bags-vs-campaign
base: nis_collision
duration: 1.0
runs: 1
collision_free_runs: 0
seed: 3
hits: {links: [1], position: [0.3, 1.0], time: [0.3, 0.5], impulse: [0.05, 0.1]}
truth: {modes: 4, perturb: {youngs_modulus: 0.03}}
calibration: {runs: 10, passes: 1, false_alarms_per_hour: 10.0, strain_model_error: measure}
parameters: {ukf: {strain_model_error_after_event: 1.0e-6}}
"""


@pytest.mark.slow
def test_calibration_from_bags_equals_the_campaigns_on_the_same_runs(tmp_path):
    """The campaign's calibration, and the same runs as bags through ``calibrate_bags``: the same numbers.

    The campaign runs its truth model in closed loop: a pass with another strain_model_error is
    another run (the controller follows the estimate). So the bags are the campaign's runs of each
    stage: the model-error pass's (made with 0) must give its estimate, the threshold runs' (made
    with the measured value, given as a number) its thresholds, tails and price table. The same
    float64 samples reach the same filter in the same order, so every number is the same bit for bit
    (compared exactly; 1e-12 relative would already catch a float32 in the data path).
    """
    from dask.distributed import Client
    from flexarm_launch.campaign_calibrate import calibrate

    c = validate_campaign(yaml.safe_load(CAMPAIGN))
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as client:
        camp = calibrate(c, tmp_path / "campaign", client, log=lambda *a, **k: None)
    sigma = camp["parameters"]["strain_model_error"]
    assert sigma > 0.0 and len(camp["model_error_passes"]) == 1
    specs = calibration_specs(c)
    pass_bags, thr_bags = [], []
    for sp in specs:
        recorded_scenario = sp.scenario  # what `flexarm launch --record` writes: the run's own scenario
        for s, bags, name in ((0.0, pass_bags, "pass"), (sigma, thr_bags, "thr")):
            sc, _ = calibration_scenario(sp, s)
            rec = simulate(sc)
            rec.scenario = dict(validate(dict(recorded_scenario)).data)
            bags.append(write_bag(tmp_path / f"{name}{sp.run_id}", rec))
    target = c["calibration"]["false_alarms_per_hour"]
    quiet = lambda *a, **k: None  # noqa: E731
    # the bags' own scenario (run_metadata) gives the filter: no --scenario
    meas = calibrate_bags(pass_bags, false_alarms_per_hour=target, passes=1, log=quiet)
    assert meas["model_error_passes"] == camp["model_error_passes"]
    thr = calibrate_bags(thr_bags, false_alarms_per_hour=target, strain_model_error=sigma, log=quiet)
    assert thr["parameters"] == camp["parameters"]  # nis_threshold, paper_threshold, strain_model_error
    assert thr["tails"] == camp["tails"]
    assert thr["price"] == camp["price"]
    assert thr["events_at_threshold_in_calibration_runs"] == camp["events_at_threshold_in_calibration_runs"]
    assert thr["hours"] == camp["hours"] and thr["runs"] == camp["runs"] == 10
    # the file the nodes read: the same ukf parameters as the campaign's calibration.yaml
    from flexarm_launch.bag_calibration import write_outputs

    yml, js = write_outputs(thr, tmp_path / "out" / "calibration.yaml")
    assert load_calibration(yml) == load_calibration(tmp_path / "campaign" / "calibration.yaml")
    assert js.name == "calibration.json" and "10 recorded collision-free bag(s)" in yml.read_text()


# --------------------------------------------------------------------------- 2. refusals
@pytest.mark.parametrize(
    ("variant", "message"),
    [
        ({"event_at": 200}, r"refused: 1 collision event\(s\) on /flexarm/collision \(the first 0\.200 s"),
        ({"contact_at": 300}, r"refused: its ground truth shows contact .*contact_force up to 2\.5 N"),
        ({"applied_at": 250}, r"refused: its ground truth shows contact .*collision_applied in 1"),
        ({"sensors": False}, r"no sensor data: no 'strain' topic and no 'potentiometer' topic"),
        ({"spacing_ns": 2_000_000}, r"samples every 2 ms, but the filter's dt is 1 ms"),
    ],
    ids=["collision-event", "contact-force", "collision-applied", "no-sensor-data", "other-dt"],
)
def test_bags_that_cannot_calibrate_are_refused_naming_them(tmp_path, variant, message):
    rec = free_run(1)
    good = write_bag(tmp_path / "good", rec)
    bad = write_bag(tmp_path / "bad", rec, origin_ns=HW_ORIGIN_NS, **variant)
    with pytest.raises(CalibrationError, match=message) as exc:
        calibrate_bags([good, bad], passes=1, log=lambda *a, **k: None)
    assert str(exc.value).startswith(f"{bad}: ")


@pytest.mark.slow
def test_cli_refuses_without_traceback_and_calibrates(tmp_path):
    recs = [free_run(s) for s in (4, 5)]
    good = [write_bag(tmp_path / f"good{i}", r) for i, r in enumerate(recs)]
    hit = write_bag(tmp_path / "hit", recs[0], event_at=100)
    touch = write_bag(tmp_path / "touch", recs[1], contact_at=100)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")

    def cli(*args: Any) -> subprocess.CompletedProcess:
        argv = [sys.executable, str(FLEXARM), "calibrate", *map(str, args)]
        return subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)

    out = tmp_path / "cal" / "calibration.yaml"
    for bad, why in ((hit, "collision event"), (touch, "shows contact")):
        res = cli(*good, bad, "--out", out, "--passes", "1")
        assert res.returncode == 2, res.stdout + res.stderr
        assert f"flexarm calibrate: {bad}: refused" in res.stderr and why in res.stderr
        assert "Traceback" not in res.stderr and not out.exists()
    res = cli(*good, "--out", out, "--passes", "1", "--false-alarms-per-hour", "10")
    assert res.returncode == 0, res.stdout + res.stderr
    assert set(load_calibration(out)) == {
        "nis_threshold",
        "paper_threshold",
        "strain_nis_threshold",
        "momentum_threshold",
        "strain_model_error",
    }
    assert (tmp_path / "cal" / "calibration.json").is_file()
    assert "1.2 s = 0.0003333 h" in res.stdout  # two runs of 0.6 s
    assert "nis_threshold = " in res.stdout and "paper_threshold = " in res.stdout
    assert "momentum_threshold = " in res.stdout
    assert "the data is too short to show 10 false alarm(s) per hour" in res.stdout
    assert res.stderr.count("bag 1/2") == 3  # read, the pass, the thresholds: one line per bag each


# --------------------------------------------------------------------------- 3. the clock's origin
def test_the_clock_origin_does_not_change_the_calibration(tmp_path):
    recs = [free_run(s) for s in (7, 8, 9)]
    at0 = [write_bag(tmp_path / f"a{i}", r) for i, r in enumerate(recs)]
    hw = [write_bag(tmp_path / f"h{i}", r, origin_ns=HW_ORIGIN_NS + i * 7919) for i, r in enumerate(recs)]
    quiet = lambda *a, **k: None  # noqa: E731
    a = calibrate_bags(at0, passes=2, log=quiet)
    h = calibrate_bags(hw, passes=2, log=quiet)
    assert [b["clock_first_stamp_ns"] for b in h["bags"]] == [HW_ORIGIN_NS + i * 7919 for i in range(3)]
    for s in (a, h):
        assert [b["samples"] for b in s["bags"]] == [601, 601, 601]
        assert all(b["assembler_counters"]["off_grid"] == 0 for b in s["bags"])
        del s["bags"]
    assert a == h  # every number: model error passes, thresholds, tails, price, rate shown


def test_a_driver_without_effort_calibrates_from_its_torque_commands(tmp_path):
    # the ukf node's rule: no effort -> the torque_command stamped t_{k-1} (what the plant then applied)
    recs = [free_run(s) for s in (11, 12)]
    with_effort = [write_bag(tmp_path / f"e{i}", r) for i, r in enumerate(recs)]
    without = [
        write_bag(tmp_path / f"n{i}", r, effort=False, origin_ns=HW_ORIGIN_NS) for i, r in enumerate(recs)
    ]
    quiet = lambda *a, **k: None  # noqa: E731
    a = calibrate_bags(with_effort, passes=1, log=quiet)
    b = calibrate_bags(without, passes=1, log=quiet)
    assert all(x["assembler_counters"]["torque_fallbacks"] == 0 for x in b["bags"])
    assert a["parameters"] == b["parameters"] and a["tails"] == b["tails"]
    assert a["model_error_passes"] == b["model_error_passes"]


# --------------------------------------------------------------------------- the rate the data shows
def test_the_false_alarm_interval_is_the_exact_poisson_one():
    lo, hi = poisson_interval(0, 2.0)
    assert lo == 0.0 and hi == pytest.approx(-math.log(0.025) / 2.0, rel=1e-9)  # 3.69 / h
    lo, hi = poisson_interval(5, 10.0)  # Garwood's table: 5 events -> [1.623, 11.668]
    assert lo == pytest.approx(0.1623, abs=1e-4) and hi == pytest.approx(1.1668, abs=1e-4)
    short = rate_shown(0, 2.9, 1.0)
    assert not short["shows_target"] and short["hours_needed_without_event"] == pytest.approx(2.996, abs=1e-3)
    assert rate_shown(0, 3.0, 1.0)["shows_target"]
    assert not rate_shown(1, 3.0, 1.0)["shows_target"]
