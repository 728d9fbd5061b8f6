# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A CPU of the loop's own (flexarm_sim.realtime): the plan, pinning, moving a process's threads.

The plan is checked on CPU sets this machine need not have; pinning and moving on the real
affinity of this machine's CPUs (those tests need two, as the container does to pin at all).
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest
from flexarm_sim.realtime import LoopCpu, move_process, pin_loop_thread, plan_loop_cpu, rt_runtime_limited

CPUS = sorted(os.sched_getaffinity(0))
two_cpus = pytest.mark.skipif(len(CPUS) < 2, reason="pinning needs two CPUs or more")


def test_auto_takes_the_last_cpu_and_leaves_the_others() -> None:
    p = plan_loop_cpu("auto", allowed={0, 3, 5})
    assert p.pinned and p.cpu == 5 and p.others == {0, 3}
    assert plan_loop_cpu("3", allowed={0, 3, 5}) == LoopCpu(3, frozenset({0, 5}))
    assert plan_loop_cpu(0, allowed={0, 1}).cpu == 0


def test_one_cpu_or_none_means_not_pinned() -> None:
    assert not plan_loop_cpu("auto", allowed={2}).pinned  # the telemetry needs a CPU too
    p = plan_loop_cpu("none", allowed={0, 1})
    assert not p.pinned and p.others == {0, 1}
    assert not plan_loop_cpu("-1", allowed={0, 1}).pinned


@pytest.mark.parametrize(
    ("request_", "allowed", "words"),
    [
        ("7", {0, 1}, "CPU 7 is not one this process may use"),
        ("1", {1}, "the only one"),
        ("fast", {0, 1}, "not auto, none or a CPU number"),
    ],
)
def test_a_bad_request_names_the_key(request_: str, allowed: set[int], words: str) -> None:
    with pytest.raises(ValueError, match="loop_cpu") as err:
        plan_loop_cpu(request_, allowed=allowed)
    assert words in str(err.value)


def test_the_default_plan_is_this_process_s_cpus() -> None:
    p = plan_loop_cpu("auto")
    assert p.pinned == (len(CPUS) >= 2)
    assert set(p.others) | ({p.cpu} if p.pinned else set()) == set(CPUS)


@two_cpus
def test_move_process_moves_every_thread_of_a_child() -> None:
    code = "import threading, time; [threading.Thread(target=time.sleep, args=(30,), daemon=True).start() for _ in range(3)]; print('up', flush=True); time.sleep(30)"  # noqa: E501
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "up"
        assert move_process(child.pid, {CPUS[0]}) == 4  # the main thread and the three
        for tid in os.listdir(f"/proc/{child.pid}/task"):
            assert os.sched_getaffinity(int(tid)) == {CPUS[0]}
    finally:
        child.kill()
        child.wait()
    assert move_process(child.pid, {CPUS[0]}) == 0  # gone: nothing to move, no error


@two_cpus
def test_pin_loop_thread_has_the_cpu_alone_in_its_process() -> None:
    before = set(os.sched_getaffinity(0))
    placement = plan_loop_cpu("auto")
    out: dict = {}
    gate = threading.Event()
    bystander = threading.Thread(target=gate.wait, daemon=True)  # another thread of this process
    bystander.start()

    def loop() -> None:
        out["note"] = pin_loop_thread(placement)
        out["mine"] = os.sched_getaffinity(0)
        out["bystander"] = os.sched_getaffinity(bystander.native_id)
        out["main"] = os.sched_getaffinity(threading.main_thread().native_id)

    t = threading.Thread(target=loop)
    t.start()
    t.join()
    gate.set()
    move_process(os.getpid(), before)  # put this test process back
    assert out["mine"] == {placement.cpu}
    assert out["bystander"] == out["main"] == set(placement.others)
    assert f"alone on CPU {placement.cpu}" in out["note"]


def test_not_pinned_leaves_the_thread_where_it_is() -> None:
    before = os.sched_getaffinity(0)
    assert pin_loop_thread(LoopCpu(None, frozenset(CPUS))) == "loop thread not pinned"
    assert os.sched_getaffinity(0) == before


def test_rt_runtime_limit_is_read_from_the_kernel() -> None:
    path = "/proc/sys/kernel/sched_rt_runtime_us"
    if os.path.exists(path):
        with open(path, encoding="ascii") as f:
            assert rt_runtime_limited() == (int(f.read()) != -1)
    else:
        assert rt_runtime_limited() is True  # unknown: assume the limit
