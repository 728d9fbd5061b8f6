# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Floor of a lockstep loop across three Python processes: a ring of empty callbacks.

Three processes (like plant -> ukf -> smc -> plant) pass one ``flexarm_msgs/Strain``
around a ring with the contract's QoS (``DATA_QOS``) and the nodes' executor
(EventsExecutor); each callback only republishes. The time per round trip is
what three DDS hops cost on this machine with no work at all: a lockstep loop
of the graph cannot be faster. ``python bench/ring_floor.py`` starts the two
relays itself and prints the figure; ``--role 1|2`` is a relay.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time


def _relay_or_lead(role: int, rounds: int, busy_us: float) -> int:
    import rclpy
    from flexarm_sim.ros_common import DATA_QOS
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from flexarm_msgs.msg import Strain

    rclpy.init()
    node = rclpy.create_node(f"ring_floor_{role}")
    pub = node.create_publisher(Strain, f"ring_floor_{(role + 1) % 3}", DATA_QOS)
    state = {"k": 0, "t0": 0.0, "done": False}
    warm = 200

    def on_msg(msg: Strain) -> None:
        if role == 0:
            state["k"] += 1
            if state["k"] == warm:
                state["t0"] = time.perf_counter()
            if state["k"] == warm + rounds:
                dt = time.perf_counter() - state["t0"]
                print(f"{1e6 * dt / rounds:.0f}", flush=True)
                state["done"] = True
                return
        if busy_us > 0.0:  # stand-in for a node's work per sample
            end = time.perf_counter() + busy_us * 1e-6
            while time.perf_counter() < end:
                pass
        pub.publish(msg)

    node.create_subscription(Strain, f"ring_floor_{role}", on_msg, DATA_QOS)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        if role == 0:
            deadline = time.monotonic() + 20.0
            while (pub.get_subscription_count() < 1 or node.count_publishers("ring_floor_0") < 1) and (
                time.monotonic() < deadline
            ):
                ex.spin_once(timeout_sec=0.05)
            time.sleep(0.5)
            pub.publish(Strain())
        while rclpy.ok() and not state["done"]:
            ex.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ex.shutdown()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def measure(rounds: int = 3000, busy_us: float = 0.0, domain: str = "46") -> float:
    """Microseconds per round trip of the three-process ring (relays started and stopped here)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=domain)
    me = [sys.executable, os.path.abspath(__file__), "--busy-us", str(busy_us)]
    relays = [subprocess.Popen([*me, "--role", str(r)], env=env) for r in (1, 2)]
    try:
        out = subprocess.run(
            [*me, "--role", "0", "--rounds", str(rounds)],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        if out.returncode != 0 or not out.stdout.strip():
            raise RuntimeError(f"ring lead failed ({out.returncode}): {out.stderr[-2000:]}")
        return float(out.stdout.strip().splitlines()[-1])
    finally:
        for p in relays:
            p.terminate()
        for p in relays:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def timer_floor(periods: int = 3000, period_s: float = 1e-3) -> tuple[float, float, float]:
    """Wake-up lateness of a bare Python thread on absolute 1 ms deadlines (no ROS, nothing else).

    Returns (median lateness in us, p99 in us, share of wake-ups more than half a period
    late). A realtime plant loop cannot be more punctual than this.
    """
    import threading

    import numpy as np

    late = np.zeros(periods)

    def loop() -> None:
        t0 = time.monotonic_ns()
        step = int(period_s * 1e9)
        for k in range(periods):
            deadline = t0 + (k + 1) * step
            now = time.monotonic_ns()
            if deadline > now:
                time.sleep((deadline - now) * 1e-9)
            late[k] = (time.monotonic_ns() - deadline) * 1e-3

    th = threading.Thread(target=loop)
    th.start()
    th.join()
    return float(np.median(late)), float(np.percentile(late, 99)), float(np.mean(late > 0.5e6 * period_s))


def main() -> int:
    """Relay (``--role 1|2``), lead (``--role 0``), or the whole measurement (no ``--role``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--role", type=int, choices=(0, 1, 2))
    ap.add_argument("--rounds", type=int, default=3000)
    ap.add_argument("--busy-us", type=float, default=0.0, help="busy work per callback, us")
    a = ap.parse_args()
    if a.role is not None:
        return _relay_or_lead(a.role, a.rounds, a.busy_us)
    us = measure(a.rounds, a.busy_us)
    print(f"3-process ring, empty callbacks: {us:.0f} us per round trip ({1e6 / us:.0f} loops/s)")
    med, p99, share = timer_floor()
    print(
        f"bare 1 kHz thread: lateness median {med:.0f} us, p99 {p99:.0f} us, "
        f"{100 * share:.1f} % > 0.5 ms late"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
