# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm info BAG``: what a bag holds, printed like ``ros2 bag info`` (pure, no rclpy).

Options: ``--json`` prints :func:`flexarm_tools.bag.info` as JSON; ``--recover`` first
makes a bag whose recorder was killed complete again (:func:`flexarm_tools.bag.recover`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

from . import bag


def human_size(n: int) -> str:
    """Return a byte count as ros2 bag info prints it (``1.2 MiB``)."""
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"


def format_time(ns: int) -> str:
    """Return ``Mon dd yyyy HH:MM:SS.nnnnnnnnn (s.nnnnnnnnn)`` in local time, like ros2 bag info."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    local = time.strftime("%b %e %Y %H:%M:%S", time.localtime(sec))
    return f"{local}.{nsec:09d} ({sec}.{nsec:09d})"


def format_info(d: dict[str, Any]) -> str:
    """Return the text report of a :func:`flexarm_tools.bag.info` dict."""
    dur_s, dur_ns = divmod(d["duration_ns"], 1_000_000_000)
    if d["complete"]:
        state = "complete" if d["has_metadata_yaml"] else "complete, metadata.yaml missing (use --recover)"
    else:
        state = "TRUNCATED (recorder killed or still recording; use --recover)"
    if d["metadata_consistent"] is False:
        state += "; metadata.yaml disagrees with the file"
    lines = [
        f"Files:             {', '.join(d['files'])}",
        f"Bag size:          {human_size(d['size_bytes'])}",
        f"Storage id:        {d['storage_identifier']}",
        f"ROS Distro:        {d['ros_distro'] or 'unknown'}",
        f"State:             {state}",
        f"Duration:          {dur_s}.{dur_ns:09d}s",
        f"Start:             {format_time(d['start_ns'])}",
        f"End:               {format_time(d['end_ns'])}",
        f"Messages:          {d['message_count']}",
    ]
    topics = d["topics"]
    if not topics:
        lines.append("Topic information: ")
    width_t = max((len(t["name"]) for t in topics), default=0)
    width_y = max((len(t["type"]) for t in topics), default=0)
    width_c = max((len(str(t["count"])) for t in topics), default=0)
    for i, t in enumerate(topics):
        head = "Topic information: " if i == 0 else " " * 19
        lines.append(
            f"{head}Topic: {t['name']:<{width_t}} | Type: {t['type']:<{width_y}} | "
            f"Count: {t['count']:>{width_c}} | Serialization Format: {t['serialization_format']}"
        )
    if d.get("partial_chunk_messages"):
        lines.append(f"Salvaged:          {d['partial_chunk_messages']} messages of a truncated chunk")
    for p in d.get("problems", []):
        lines.append(f"Problem:           {p}")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Print the report of a bag; returns 0, 1 if it cannot be read."""
    p = argparse.ArgumentParser(prog="flexarm info", description="Show what a flexarm bag holds.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--json", action="store_true", help="print the info dict as JSON")
    p.add_argument("--recover", action="store_true", help="first rewrite a truncated bag readable")
    a = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if a.recover:
            r = bag.recover(a.bag)
            if r.rewritten or r.metadata_written:
                what = "rewritten" if r.rewritten else "metadata.yaml regenerated"
                print(f"recovered {r.path}: {r.message_count} messages ({what})", file=sys.stderr)
        d = bag.info(a.bag)
    except (bag.BagError, OSError) as exc:
        print(f"flexarm info: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(json.dumps(d, indent=2) + "\n" if a.json else format_info(d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
