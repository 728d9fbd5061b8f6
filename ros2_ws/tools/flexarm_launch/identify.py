# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm identify BAG [BAG…] --out arm_params.yaml``: the arm's model fitted to recordings (issue #24).

Reads the strain, potentiometer and applied-torque samples of collision-free bags of any driver
(:mod:`flexarm_tools.sensor_record`; a bag with a collision event or a contact is refused, named),
fits the shared model's physical parameters by output-error least squares
(:func:`flexarm_sim.core.identification.identify`) and writes

* ``--out`` (``arm_params.yaml``): a complete arm parameter file, the identified values in it,
  what the nodes take as ``params_file`` (plant) / ``arm_params_file`` (ukf, smc);
* beside it ``NAME.nodes.yaml``: a ROS 2 parameter file pointing the ukf and the smc at it (the
  scenario key ``parameter_files: [NAME.nodes.yaml]`` of ``flexarm launch`` / ``run`` / ``campaign``,
  or ``--ros-args --params-file``), ``NAME.json`` (everything printed) and ``NAME.png`` (measured
  against simulated strain on three segments).

It prints the estimates with 95 % intervals, the residual per channel against the measured
sensor noise, the modal frequencies before and after; a bag of a simulated arm (its metadata,
:mod:`flexarm_tools.run_metadata`) also gets the errors against its truth.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flexarm_sim import exit_codes

CHANNELS = ("strain y1", "strain y2", "theta1", "theta2")


def _records(bags: list[str], max_duration: float | None) -> tuple[list[Any], float, list[dict[str, Any]]]:
    """The collision-free records of ``bags`` (contiguous runs of samples), their dt, their truths.

    A bag is refused (ValueError naming every refused bag) with a collision event, contact in its
    ground truth or no sensor data; a gap in the samples (a driver restart) splits it into records.
    """
    from flexarm_sim.core.identification import Record
    from flexarm_tools.run_metadata import read_run_metadata
    from flexarm_tools.sensor_bag import BagDataError, read_bag

    records, truths, problems = [], [], []
    dt_ns = None
    for bag in bags:
        try:
            t, y, f = read_bag(bag).samples()
        except BagDataError as exc:
            problems.append(str(exc))
            continue
        if len(t) < 3:
            problems.append(f"{bag}: fewer than three samples with both strain and potentiometer")
            continue
        step = int(np.median(np.diff(t)))
        if dt_ns is not None and abs(step - dt_ns) > 1_000:
            problems.append(f"{bag}: sample period {step * 1e-6:.3f} ms, the others' {dt_ns * 1e-6:.3f} ms")
            continue
        dt_ns = step
        cuts = np.flatnonzero(np.abs(np.diff(t) - step) > 1_000) + 1  # gaps: records of their own
        for i, (ya, fa) in enumerate(zip(np.split(y, cuts), np.split(f, cuts), strict=True)):
            if max_duration is not None:
                n = int(round(max_duration / (step * 1e-9))) + 1
                ya, fa = ya[:n], fa[:n]
            if len(ya) > 2:
                records.append(Record(f"{bag}" + (f" (part {i + 1})" if len(cuts) else ""), ya, fa))
        truths.append(read_run_metadata(bag).get("arm_parameters") or {})
    if problems:
        raise ValueError("refused:\n  " + "\n  ".join(problems))
    assert dt_ns is not None
    return records, dt_ns * 1e-9, truths


def write_arm_file(path: Path, values: dict[str, Any], result: Any, bags: list[str]) -> None:
    """A complete arm_params.yaml with the identified values, and where they come from."""
    head = (
        "# flexarm identify: arm parameters fitted to "
        f"{len(bags)} recording(s) ({result.samples * float(values['dt']):.1f} s of segments),\n"
        f"# N = {result.n_modes} modes, output-error least squares on the shared model.\n"
        "# Fitted (95 % interval):\n"
        + "".join(
            f"#   {k}: {result.estimate[k]:.6g} ({result.ci95[k][0]:.6g} .. {result.ci95[k][1]:.6g}),"
            f" nominal {result.nominal[k]:.6g}"
            + ("" if result.identifiable[k] else " (not identifiable from the data: kept nominal)")
            + "\n"
            for k in result.keys
        )
        + "# The others: the nominal file's. Use: plant params_file / ukf, smc arm_params_file, or the\n"
        "# scenario key parameter_files: [the .nodes.yaml beside this file].\n"
    )
    out = {k: (int(v) if k == "n_modes" else float(v)) for k, v in values.items()}
    path.write_text(head + yaml.safe_dump(out, sort_keys=False))


def run(args: argparse.Namespace) -> int:
    """Entry point of ``flexarm identify``."""
    from flexarm_sim.core.identification import DEFAULT_KEYS, NOT_FITTABLE, identify
    from flexarm_sim.core.model import FlexArmModel
    from flexarm_sim.core.params import load_params

    keys = tuple(k.strip() for k in args.params.split(",") if k.strip()) if args.params else DEFAULT_KEYS
    try:
        base = load_params(args.arm_params or None)
    except Exception as exc:  # noqa: BLE001 - a user's file: report it
        print(f"flexarm identify: --arm-params: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    unknown = [k for k in keys if k not in base.as_dict() or k in NOT_FITTABLE]
    if unknown:
        fittable = sorted(set(base.as_dict()) - NOT_FITTABLE)
        print(
            f"flexarm identify: --params: {', '.join(unknown)} not fittable; keys of arm_params.yaml: "
            + ", ".join(fittable),
            file=sys.stderr,
        )
        return exit_codes.BAD_PARAMETER
    try:
        records, dt, truths = _records(args.bags, args.max_duration)
    except ValueError as exc:
        print(f"flexarm identify: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    modes = int(args.modes) if args.modes else int(base.n_modes)
    base = load_params(args.arm_params or None, overrides={"dt": dt, "n_modes": modes})
    total = sum(len(r.y) - 1 for r in records) * dt
    print(
        f"flexarm identify: {len(records)} record(s), {total:.1f} s of samples at {dt * 1e3:g} ms; "
        f"fitting {', '.join(keys)}"
    )
    res = identify(
        base,
        records,
        keys=keys,
        n_modes=modes,
        segment_s=args.segment,
        max_nfev=args.max_evaluations,
        progress=lambda m: print(m, file=sys.stderr),
        band_hz=args.band if args.band in ("auto", "none") else float(args.band),
        high_band_weight=args.high_band_weight,
    )
    truth = truths[0] if truths and all(t == truths[0] for t in truths) and truths[0] else None
    lines = [
        f"{'parameter':<22}{'nominal':>12}{'identified':>13}   95 % interval"
        + ("        truth   error" if truth else "")
    ]
    for k in res.keys:
        lo, hi = res.ci95[k]
        line = f"{k:<22}{res.nominal[k]:>12.5g}{res.estimate[k]:>13.5g}   [{lo:.5g}, {hi:.5g}]"
        if not res.identifiable[k]:
            line += "  not identifiable from these data: kept nominal"
        if truth and k in truth:
            line += f"  {truth[k]:>11.5g}  {100 * (res.estimate[k] / truth[k] - 1):+6.2f} %"
        lines.append(line)
    lines.append("residual RMS per channel against the measured sensor noise (nominal -> identified):")
    for c, name in enumerate(CHANNELS):
        lines.append(
            f"  {name:<10} noise {res.noise_std[c]:.3g}: {res.residual_rms_nominal[c]:.3g} -> "
            f"{res.residual_rms[c]:.3g} ({res.residual_rms[c] / res.noise_std[c]:.2f} x noise)"
        )
    f0, f1 = res.frequencies_nominal_hz, res.frequencies_hz
    hz = lambda f: ", ".join(f"{x:.3f}" for x in f[:4])  # noqa: E731
    lines.append(f"coupled modal frequencies at theta = 0 (Hz): nominal {hz(f0)} -> identified {hz(f1)}")
    if truth:
        tmodel = FlexArmModel(
            load_params(None, overrides={**truth}), n_modes=int(truth.get("n_modes", modes))
        )
        ft = tmodel.natural_frequencies()
        lines.append(
            f"  truth (its N = {tmodel.n_modes}): {hz(ft)}; identified first two "
            f"off by {100 * (f1[0] / ft[0] - 1):+.2f} %, {100 * (f1[1] / ft[1] - 1):+.2f} %"
        )
    lines.append(
        f"{res.segments} segments of {args.segment:g} s, {res.nfev} model evaluations, {res.wall_s:.0f} s; "
        f"interval inflation for correlated residuals x{res.correlation_inflation:.1f}; "
        + (f"errors above {res.band_hz:.1f} Hz weighted x{args.high_band_weight:g}; " if res.band_hz else "")
        + res.message
    )
    print("\n".join(lines))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    values = res.params.as_dict()
    write_arm_file(out, values, res, args.bags)
    nodes = out.with_name(out.stem + ".nodes.yaml")
    doc = {f"/**/{n}": {"ros__parameters": {"arm_params_file": str(out.resolve())}} for n in ("ukf", "smc")}
    nodes.write_text(
        "# flexarm identify: the ukf and the smc on the identified arm model (scenario key parameter_files)\n"
        + yaml.safe_dump(doc, sort_keys=True)
    )
    report = {
        "bags": args.bags,
        "keys": list(res.keys),
        "n_modes": res.n_modes,
        "nominal": res.nominal,
        "estimate": res.estimate,
        "ci95": res.ci95,
        "identifiable": res.identifiable,
        "truth": {k: truth[k] for k in res.keys} if truth else None,
        "noise_std": res.noise_std.tolist(),
        "residual_rms": res.residual_rms.tolist(),
        "residual_rms_nominal": res.residual_rms_nominal.tolist(),
        "frequencies_nominal_hz": f0.tolist(),
        "frequencies_hz": f1.tolist(),
        "segments": res.segments,
        "segment_s": args.segment,
        "evaluations": res.nfev,
        "wall_s": res.wall_s,
        "correlation_inflation": res.correlation_inflation,
        "band_hz": res.band_hz,
        "high_band_weight": args.high_band_weight,
        "message": res.message,
    }
    out.with_suffix(".json").write_text(json.dumps(report, indent=2))
    plot = _plot(res, dt, out.with_suffix(".png"))
    print(f"wrote {out}, {nodes.name}, {out.with_suffix('.json').name}" + (f", {plot.name}" if plot else ""))
    return 0


def _plot(res: Any, dt: float, path: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    ex = res.examples
    fig, axes = plt.subplots(2, len(ex), figsize=(4.5 * len(ex), 5.5), squeeze=False, sharey="row")
    for j, e in enumerate(ex):
        t = (e["k0"] + np.arange(len(e["measured"]))) * dt
        for c in range(2):
            ax = axes[c][j]
            ax.plot(t, e["measured"][:, c], ".", ms=1.5, color="0.4", label="measured")
            ax.plot(t, e["simulated"][:, c], "-", lw=1.2, color="C3", label="identified model")
            ax.set_xlabel("t from the record's start (s)")
            if j == 0:
                ax.set_ylabel(f"strain y{c + 1}")
        axes[0][j].set_title(Path(e["record"]).name, fontsize=8)
    axes[0][0].legend(fontsize=8)
    fig.suptitle("flexarm identify: measured against simulated strain (segments fitted from their start)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def add_parser(sub: Any) -> None:
    """Register ``flexarm identify`` on an argparse subparsers object."""
    p = sub.add_parser(
        "identify", help="fit the arm's physical parameters to collision-free recordings (bags of any driver)"
    )
    p.add_argument(
        "bags", nargs="+", metavar="BAG", help="collision-free bags (e.g. of the identification scenario)"
    )
    p.add_argument(
        "--out", required=True, metavar="FILE", help="the arm parameter file to write (arm_params.yaml)"
    )
    p.add_argument(
        "--params",
        metavar="KEY,…",
        help="arm_params.yaml keys to fit (default: youngs_modulus, tip_mass1, tip_mass2, hub_inertia1, "
        "hub_inertia2, kelvin_voigt_damping)",
    )
    p.add_argument(
        "--modes",
        type=int,
        default=None,
        metavar="N",
        help="modes per link of the fitted model (default: the file's)",
    )
    p.add_argument(
        "--arm-params",
        metavar="FILE",
        default=None,
        help="the nominal arm file to start from (default: the package's)",
    )
    p.add_argument(
        "--band",
        default="auto",
        metavar="HZ|auto|none",
        help="corner of the frequency weighting (auto: below the model's highest pair of modes)",
    )
    p.add_argument(
        "--high-band-weight",
        type=float,
        default=0.1,
        metavar="W",
        help="weight of the output errors above the corner (0.1; 1: a plain output-error fit)",
    )
    p.add_argument("--segment", type=float, default=0.5, metavar="S", help="segment length (s, default 0.5)")
    p.add_argument(
        "--max-duration", type=float, default=None, metavar="S", help="use the first S seconds of each bag"
    )
    p.add_argument(
        "--max-evaluations",
        type=int,
        default=60,
        metavar="N",
        help="least-squares evaluations per stage (60)",
    )
    p.set_defaults(func=run)
