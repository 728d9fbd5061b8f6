# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The CPU wake-up latency request (flexarm_sim.realtime.CpuLatencyRequest) and its setting.

The request is written to a file of the test's own (the bytes the kernel takes), to a path that
cannot be opened (never an error), and to the real device: there the kernel's current value is
read back while the request is held and after it is released.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest
from flexarm_sim.realtime import CPU_LATENCY_DEVICE, CpuLatencyRequest, parse_cpu_latency


@pytest.mark.parametrize(
    ("text", "value"), [("none", None), ("OFF", None), (None, None), ("0", 0), (" 25 ", 25), (7, 7)]
)
def test_parse_takes_none_or_whole_microseconds(text: object, value: int | None) -> None:
    assert parse_cpu_latency(text) == value


@pytest.mark.parametrize(
    ("text", "words"), [("fast", "is not none or whole"), ("1.5", "is not none or whole"), ("-1", "negative")]
)
def test_a_bad_value_names_the_key(text: str, words: str) -> None:
    with pytest.raises(ValueError, match=rf"^--cpu-latency-us: .*{words}"):
        parse_cpu_latency(text, key="--cpu-latency-us")


def _open_fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


def test_the_request_is_written_as_the_kernel_takes_it_and_closed_after(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    before = _open_fds()
    with CpuLatencyRequest(25, path=str(dev)) as req:
        assert req.held and "held at 25 us" in req.note
        assert struct.unpack("=i", dev.read_bytes()) == (25,)  # one native 32-bit integer, us
        assert len(_open_fds() - before) == 1  # the descriptor that holds it stays open
    assert not req.held and _open_fds() == before
    req.release()  # twice: nothing left to close


def test_zero_says_the_idle_cpus_poll(tmp_path: Path) -> None:
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    with CpuLatencyRequest(0, path=str(dev)) as req:
        assert "held at 0 us" in req.note and "poll" in req.note


def test_a_device_that_cannot_be_opened_is_not_an_error(tmp_path: Path) -> None:
    before = _open_fds()
    with CpuLatencyRequest(0, path=str(tmp_path / "missing" / "cpu_dma_latency")) as req:
        assert not req.held
        assert req.note.startswith("CPU wake-up latency: not held (") and "missing" in req.note
    assert _open_fds() == before


def test_none_requests_nothing(tmp_path: Path) -> None:
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    with CpuLatencyRequest(None, path=str(dev)) as req:
        assert not req.held and req.note == "CPU wake-up latency: not requested"
    assert dev.read_bytes() == b""


def _kernel_value() -> int:
    fd = os.open(CPU_LATENCY_DEVICE, os.O_RDONLY)
    try:
        return struct.unpack("=i", os.read(fd, 4))[0]
    finally:
        os.close(fd)


@pytest.mark.skipif(not os.path.exists(CPU_LATENCY_DEVICE), reason="no PM QoS device on this machine")
def test_the_kernel_applies_the_request_while_it_is_held() -> None:
    if not os.access(CPU_LATENCY_DEVICE, os.W_OK):
        with CpuLatencyRequest(0) as req:  # not root: refused, said so, nothing raised
            assert not req.held and "not held" in req.note
        return
    before = _kernel_value()
    if before == 0:
        pytest.skip("another process holds 0 us now: a held request would not show")
    with CpuLatencyRequest(0) as req:
        assert req.held
        assert _kernel_value() == 0  # the smallest request held is the CPUs' latency target
    assert _kernel_value() == before  # the kernel dropped it with the descriptor
