# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop container's telemetry: its topics published (and recorded) off the loop's thread.

The loop thread (``container.py``) calls the nodes' callbacks directly; what the nodes publish is
still every contract topic (``strain`` ... ``loop_status``, ``/clock``). Publishing it costs as
much as the control chain itself here (8 messages a sample: the rclpy conversion and the DDS
write, ~15 us each inside the loop), and recording it costs as much again; one Python process
cannot do that work beside the loop, as its threads share one interpreter lock. So, as
ros2_control's ``RealtimePublisher`` hands its messages to a non-realtime thread, the loop hands
them to a **telemetry process** (``--telemetry process``, the default):

* each node publisher of a contract topic in the container is replaced by a
  :class:`LinkPublisher` (same ``topic_name``, ``msg_type``, ``qos_profile``): its ``publish``
  serializes the message (``cdr_encoder``: the one conversion left in the loop; rclpy's
  ``serialize_message`` for a type it does not write) and
  appends the CDR bytes, framed, to a buffer that :meth:`TelemetryLink.flush` writes to a pipe
  once per cycle (one system call);
* the telemetry process (``python -m flexarm_launch.telemetry``, node ``telemetry`` in the
  graph's namespace) publishes those bytes on writers with the same QoS (``publish_raw``), in the
  order the loop made them, and records them (``--record``: :class:`flexarm_tools.
  inprocess_recorder.InProcessRecorder`, the separate recorder's bag, message for message).

Flow: in lockstep the pipe write blocks, so a slow reader (a keep-all recorder elsewhere, holding
the telemetry writers' flow control) slows the loop and nothing is lost, as for the separate
graph; in realtime it never blocks: what the pipe cannot take waits in the loop's buffer for the
next cycle (its peak is reported), nothing is dropped. The end: closing the pipe (the container's
exit, a SIGINT/SIGTERM to it, even its SIGKILL) makes the telemetry process publish and record
what is left, finish the bag, wait for the readers' acknowledgements and exit; it ignores
SIGINT/SIGTERM itself (a terminal's Ctrl-C reaches the whole process group), so it never loses
what the loop already made. ``get_subscription_count`` of a :class:`LinkPublisher` is the
telemetry writer's, reported back every 0.1 s.

``--telemetry inline`` keeps the same path in the loop's process (:class:`InlineLink`: the node
publishers send the serialized bytes themselves, after the write, and the recorder writes them):
one process, the slower loop.

Wire format of the pipe: per message ``<HI`` (topic index, length) then the CDR bytes. Back
channel (telemetry -> container, text lines): ``ready``, ``subs {json}``, ``done {json}``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

#: Frame header: topic index (u16), CDR length (u32), little endian.
FRAME = struct.Struct("<HI")
#: Pipe capacity asked for (Linux: F_SETPIPE_SZ; /proc/sys/fs/pipe-max-size is 1 MiB by default).
PIPE_BYTES = 1 << 20
F_SETPIPE_SZ = 1031
#: How long the container waits for the telemetry process to be ready, and then to finish.
READY_TIMEOUT_S = 60.0
FINISH_TIMEOUT_S = 120.0
#: The loop writes its queued messages to the pipe once they are this many bytes, or this old (ns):
#: about 16 cycles of a lockstep run, a few milliseconds of telemetry delay in realtime.
BATCH_BYTES = 16 * 1024
BATCH_NS = 5_000_000
#: How often the telemetry process reports its writers' subscription counts (s).
SUBS_PERIOD_S = 0.1


class TelemetryError(RuntimeError):
    """The telemetry process failed to start or went away."""


def _qos_fields(qos: Any) -> dict[str, int]:
    return {
        "history": int(qos.history),
        "depth": int(qos.depth),
        "reliability": int(qos.reliability),
        "durability": int(qos.durability),
    }


def _qos_profile(fields: dict[str, int]) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy(fields["history"]),
        depth=int(fields["depth"]),
        reliability=ReliabilityPolicy(fields["reliability"]),
        durability=DurabilityPolicy(fields["durability"]),
    )


def _type_name(msg_type: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


class LinkPublisher:
    """Stands in for a node's publisher in the container: ``publish`` serializes and hands over."""

    def __init__(self, link: Any, index: int, original: Any) -> None:
        from flexarm_launch.cdr_encoder import serializer

        self._link, self._index = link, index
        # the compiled CDR encoder of the type (3-10x rclpy's serialize_message), else rclpy's
        self._serialize, self.serializer = serializer(original.msg_type)
        self.topic_name = original.topic_name
        self.msg_type = original.msg_type
        self.qos_profile = original.qos_profile

    def publish(self, msg: Any) -> None:
        """Serialize ``msg`` (bytes are taken as they are) and queue it for the telemetry writer."""
        self._link.append(self._index, msg if isinstance(msg, bytes) else self._serialize(msg))

    def get_subscription_count(self) -> int:
        """Readers matched by the telemetry writer of this topic."""
        return self._link.subscription_count(self.topic_name)

    def destroy(self) -> None:
        """Nothing to release here (the writer is the telemetry process's)."""


class _Link:
    """What both links share: adopting the node publishers, counting what was handed over."""

    def __init__(self) -> None:
        self.topics: list[str] = []
        self.sent: list[int] = []
        self._originals: list[Any] = []
        self._specs: list[dict[str, Any]] = []  # taken at adopt(): the originals may be destroyed then

    def adopt(self, nodes: Iterable[Any], extra: Sequence[tuple[Any, Any]] = ()) -> dict[Any, LinkPublisher]:
        """Replace the node publishers by :class:`LinkPublisher` s; returns {original: replacement}.

        Every ``DataPublisher`` attribute of ``nodes`` is replaced, and each of ``extra``
        ((node, publisher) pairs held elsewhere) adopted. Call before ``start``.
        """
        from flexarm_sim.ros_common import DataPublisher

        found: list[tuple[Any, str | None, Any]] = []
        for node in nodes:
            for name, value in list(vars(node).items()):
                if isinstance(value, DataPublisher):
                    found.append((node, name, value))
        found += [(node, None, pub) for node, pub in extra]
        out: dict[Any, LinkPublisher] = {}
        for node, name, pub in found:
            if pub not in out:
                if pub.topic_name in self.topics:
                    raise TelemetryError(f"{pub.topic_name}: two publishers in the container")
                out[pub] = LinkPublisher(self, len(self.topics), pub)
                self.topics.append(pub.topic_name)
                self.sent.append(0)
                self._originals.append((node, pub))
                self._specs.append(
                    {
                        "topic": pub.topic_name,
                        "type": _type_name(pub.msg_type),
                        "qos": _qos_fields(pub.qos_profile),
                    }
                )
            if name is not None:
                setattr(node, name, out[pub])
        return out

    def specs(self) -> list[dict[str, Any]]:
        """Topic, type and QoS of each adopted publisher, in topic-index order."""
        return list(self._specs)


class InlineLink(_Link):
    """``--telemetry inline``: the node publishers send the bytes themselves, the recorder in-process."""

    def __init__(self, recorder: Any = None) -> None:
        super().__init__()
        self.recorder = recorder
        self.max_backlog_bytes = 0
        self._pending: list[tuple[int, bytes]] = []

    def start(self, graph_node: Any = None) -> None:
        """Ready: the recorder takes the topics' QoS from ``graph_node``'s graph."""
        if self.recorder is not None:
            self.recorder.graph_node = graph_node

    def append(self, index: int, data: bytes) -> None:
        """Queue one message (sent at the next :meth:`flush`)."""
        self._pending.append((index, data))
        self.sent[index] += 1

    def flush(self, force: bool = False) -> None:
        """Record and publish the queued messages, in order (always all: ``force`` is implied)."""
        pending, self._pending = self._pending, []
        for index, data in pending:
            if self.recorder is not None:
                self.recorder.write(self.topics[index], data)
            self._originals[index][1].publish(data)

    def subscription_count(self, topic: str) -> int:
        """Readers matched by the node publisher of ``topic``."""
        return int(self._originals[self.topics.index(topic)][1].get_subscription_count())

    def close(self) -> dict[str, Any]:
        """Send the rest, finish the bag; what was sent per topic."""
        self.flush()
        if self.recorder is not None:
            self.recorder.close()
        return {"sent": dict(zip(self.topics, self.sent, strict=True))}


class TelemetryLink(_Link):
    """``--telemetry process``: the pipe to the telemetry process (see the module docstring).

    Parameters
    ----------
    realtime : never block the loop (non-blocking pipe, the rest waits for the next flush).
    ros_args : the container's ROS arguments (the namespace remap reaches the telemetry node).
    record : ``InProcessRecorder`` keyword arguments plus ``out`` (None: no recording).
    """

    def __init__(self, *, realtime: bool, ros_args: Sequence[str], record: dict[str, Any] | None) -> None:
        super().__init__()
        self.realtime = realtime
        self.ros_args = list(ros_args)
        self.record = record
        self.proc: subprocess.Popen | None = None
        self.max_backlog_bytes = 0
        self.result: dict[str, Any] = {}
        self._buf = bytearray()
        self._last_write_ns = 0
        self._w = self._ctl = -1
        self._ctl_buf = b""
        self._subs: dict[str, int] = {}

    def start(self, graph_node: Any = None) -> None:
        """Start the telemetry process and wait until its writers exist (``ready``)."""
        spec = {"topics": self.specs(), "record": self.record}
        fd, spec_path = tempfile.mkstemp(prefix="flexarm-telemetry-", suffix=".json")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(spec, f, default=str)
        data_r, data_w = os.pipe()
        ctl_r, ctl_w = os.pipe()
        with contextlib.suppress(OSError):  # a smaller pipe only means more cycles wait
            import fcntl

            fcntl.fcntl(data_w, F_SETPIPE_SZ, PIPE_BYTES)
        argv = [
            sys.executable, "-m", "flexarm_launch.telemetry", "--spec", spec_path,
            "--data-fd", str(data_r), "--ctl-fd", str(ctl_w), *self.ros_args,
        ]  # fmt: skip
        self.proc = subprocess.Popen(argv, pass_fds=(data_r, ctl_w))
        os.close(data_r)
        os.close(ctl_w)
        self._w, self._ctl = data_w, ctl_r
        os.set_blocking(self._ctl, False)
        end = time.monotonic() + READY_TIMEOUT_S
        while "ready" not in self._read_ctl():
            if self.proc.poll() is not None:
                code = self.proc.returncode
                raise TelemetryError(f"the telemetry process exited {code} before it was ready")
            if time.monotonic() > end:
                raise TelemetryError(f"the telemetry process was not ready within {READY_TIMEOUT_S} s")
            select.select([self._ctl], [], [], 0.05)
        with contextlib.suppress(OSError):
            os.unlink(spec_path)
        if self.realtime:
            os.set_blocking(self._w, False)

    def _read_ctl(self) -> list[str]:
        """Lines the telemetry process wrote since the last call (``subs`` lines are applied)."""
        try:
            while True:
                chunk = os.read(self._ctl, 65536)
                if not chunk:
                    break
                self._ctl_buf += chunk
        except (BlockingIOError, OSError):
            pass
        *lines, self._ctl_buf = self._ctl_buf.split(b"\n")
        out = []
        for raw in lines:
            word, _, rest = raw.decode("utf-8", "replace").partition(" ")
            if word == "subs":
                self._subs = json.loads(rest)
            elif word == "done":
                self.result = json.loads(rest)
            out.append(word)
        return out

    def append(self, index: int, data: bytes) -> None:
        """Queue one message (sent at the next :meth:`flush`)."""
        self._buf += FRAME.pack(index, len(data))
        self._buf += data
        self.sent[index] += 1

    def flush(self, force: bool = False) -> None:
        """Hand the queued messages to the pipe: all of them (lockstep) or what it takes (realtime).

        Called once per cycle, it writes only every :data:`BATCH_BYTES` bytes or :data:`BATCH_NS`
        (one system call, and one wake-up of the telemetry process, per batch); ``force``: now.
        """
        buf = self._buf
        if not buf:
            return
        now = time.perf_counter_ns()
        if not force and len(buf) < BATCH_BYTES and now - self._last_write_ns < BATCH_NS:
            return
        self._last_write_ns = now
        try:
            if self.realtime:
                try:
                    n = os.write(self._w, buf)
                except BlockingIOError:
                    n = 0
                del buf[:n]
                self.max_backlog_bytes = max(self.max_backlog_bytes, len(buf))
            else:
                view = memoryview(buf)
                done = 0
                while done < len(buf):
                    done += os.write(self._w, view[done:])
                view.release()
                buf.clear()
        except BrokenPipeError:
            try:  # the pipe breaks as the process dies; its exit status follows a moment later
                code = self.proc.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                code = None
            raise TelemetryError(f"the telemetry process went away (exit {code})") from None

    def subscription_count(self, topic: str) -> int:
        """Readers matched by the telemetry writer of ``topic`` (as last reported, every 0.1 s)."""
        self._read_ctl()
        return int(self._subs.get(topic, 0))

    def close(self) -> dict[str, Any]:
        """Send the rest, close the pipe, wait for the telemetry process to finish; its ``done`` figures."""
        if self.proc is None:
            return {}
        try:
            if self._w >= 0:
                os.set_blocking(self._w, True)
                self.realtime = False
                with contextlib.suppress(TelemetryError):
                    self.flush(force=True)
                os.close(self._w)
                self._w = -1
            try:
                self.proc.wait(FINISH_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self._read_ctl()
        finally:
            if self._ctl >= 0:
                os.close(self._ctl)
                self._ctl = -1
        self.result.setdefault("exit_code", self.proc.returncode)
        self.result["sent"] = dict(zip(self.topics, self.sent, strict=True))
        return self.result


# ---------------------------------------------------------------------- the telemetry process
def _serve(
    fd: int,
    publish: Sequence[Callable[[bytes], Any]],
    topics: Sequence[str],
    recorder: Any,
    on_idle: Callable[[], None],
) -> tuple[int, int]:
    """Publish (and record) every frame read from ``fd`` until EOF; (messages, bytes left torn)."""
    buf = bytearray()
    count = 0
    while True:
        ready, _, _ = select.select([fd], [], [], SUBS_PERIOD_S)
        if ready:
            chunk = os.read(fd, PIPE_BYTES)
            if not chunk:
                break
            buf += chunk
            off, n = 0, len(buf)
            while n - off >= FRAME.size:
                index, length = FRAME.unpack_from(buf, off)
                start = off + FRAME.size
                if n - start < length:
                    break
                data = bytes(buf[start : start + length])
                off = start + length
                if recorder is not None:
                    recorder.write(topics[index], data)
                publish[index](data)
                count += 1
            del buf[:off]
        on_idle()
    return count, len(buf)


def main(argv: Sequence[str] | None = None) -> int:
    """The telemetry process (started by :class:`TelemetryLink`); exit 0 once the pipe closed."""
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    p = argparse.ArgumentParser(prog="flexarm_launch.telemetry", description=__doc__.split("\n")[0])
    p.add_argument("--spec", required=True, type=Path)
    p.add_argument("--data-fd", required=True, type=int)
    p.add_argument("--ctl-fd", required=True, type=int)
    a = p.parse_args(argv[:cut])
    for sig in (signal.SIGINT, signal.SIGTERM):  # the end is the pipe's EOF (see the module docstring)
        signal.signal(sig, signal.SIG_IGN)
    spec = json.loads(a.spec.read_text(encoding="utf-8"))
    import rclpy
    from flexarm_sim.ros_common import data_publisher
    from flexarm_tools.recorder import message_class
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=["flexarm_telemetry", *argv[cut:]], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("telemetry")
    ctl = os.fdopen(a.ctl_fd, "w", buffering=1, encoding="utf-8")
    topics = [t["topic"] for t in spec["topics"]]
    pubs = [
        data_publisher(node, message_class(t["type"]), t["topic"], qos=_qos_profile(t["qos"]))
        for t in spec["topics"]
    ]
    recorder = None
    rec = spec.get("record")
    if rec:
        from flexarm_tools.inprocess_recorder import InProcessRecorder

        recorder = InProcessRecorder(**rec, namespace=node.get_namespace(), graph_node=node)
    ctl.write("ready\n")
    subs: dict[str, int] = {}
    last = [0.0]

    def on_idle() -> None:
        if recorder is not None:
            recorder.flush()
        now = time.monotonic()
        if now - last[0] >= SUBS_PERIOD_S:
            last[0] = now
            counts = {t: int(pb.get_subscription_count()) for t, pb in zip(topics, pubs, strict=True)}
            if counts != subs:
                subs.clear()
                subs.update(counts)
                with contextlib.suppress(OSError):
                    ctl.write("subs " + json.dumps(counts) + "\n")

    count, torn = _serve(a.data_fd, [pb.publish for pb in pubs], topics, recorder, on_idle)
    if torn:
        print(f"[telemetry] {torn} bytes of a torn last message (the loop died mid-write)", file=sys.stderr)
    if recorder is not None:
        recorder.close()
        print(f"[telemetry] {recorder.summary()}", file=sys.stderr, flush=True)
    with contextlib.suppress(OSError):
        ctl.write("done " + json.dumps({"messages": count, "torn_bytes": torn}) + "\n")
        ctl.close()
    for pb in pubs:  # waits (bounded) for the readers' acknowledgements
        node.destroy_publisher(pb)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    # Everything is finished when main returns (the bag closed, the writers acknowledged, rclpy
    # shut down); the container waits for this exit, and the interpreter's own teardown would add
    # to every run's end (as for the container): skip it.
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
