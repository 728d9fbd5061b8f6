# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the flexarm_sim core: offline plant speed and one batched RK4 step on sigma points.

* Plant (noise on, zero torque, one impulse) for N = 2 and N = 6: simulated seconds per wall
  second, with the RK4 sub-steps per 1 ms sample needed for stability (|lambda| dt < 2.8).
* One ``model.step`` on a (25, n) batch of states (the UKF's 2n+1 sigma points for N = 2;
  for N = 4 the UKF would use 2n+1 = 41, both batch sizes are shown) and on one state (the
  plant) for N = 2 and N = 4, through the compiled numba path and the numpy path side by side:
  median and p99 of the wall time per call, plus the CPU time (less sensitive to other load).
* Start-up cost of the compiled path in fresh processes: first call with an empty numba cache
  (compile, in a temporary NUMBA_CACHE_DIR) and with the cache on disk (load).
* Energy drift of the undamped, unforced arm over 10 s (RK4 numerical dissipation).

Run: ``source ros2_ws/activate && python bench/bench_sim.py`` (figures only, no pass/fail).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "flexarm_sim") not in sys.path:
    sys.path.insert(0, str(ROOT / "flexarm_sim"))

from flexarm_sim.core.model import FlexArmModel  # noqa: E402
from flexarm_sim.core.params import load_params  # noqa: E402
from flexarm_sim.core.simulation import Impulse, Plant  # noqa: E402


def bench_plant(n_modes: int, seconds: float) -> None:
    """Print simulated seconds per wall second of the Plant (noise on, one impulse)."""
    m = FlexArmModel(load_params(), n_modes)
    fast = m.warmup()  # load / compile the numba kernels outside the timing
    sub = m.stable_substeps()
    plant = Plant(m, seed=0, substeps=sub)
    plant.reset(m.state(theta=(0.60, -0.72)))
    plant.schedule(Impulse(link=1, position=0.15, time=0.5 * seconds, impulse=1.0))
    K = round(seconds / m.dt)
    f = np.zeros(2)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(K):
        plant.measure()
        plant.step(f)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"plant N={n_modes} ({'numba' if fast else 'numpy'}): max stable RK4 step "
        f"{m.max_stable_dt() * 1e3:.3f} ms -> {sub} substep(s) per "
        f"{m.dt * 1e3:g} ms sample; {seconds:g} s simulated in {wall:.2f} s wall ({cpu:.2f} s CPU): "
        f"{seconds / wall:.2f} simulated s per wall s ({wall / K * 1e6:.0f} us per sample)"
    )


def bench_step(n_modes: int, batch: int, reps: int) -> None:
    """Print median / p99 of one batched model.step call, compiled (numba) and numpy path alternating."""
    m = FlexArmModel(load_params(), n_modes)
    fast = m.warmup()
    rng = np.random.default_rng(0)
    V = np.zeros((batch, m.n_state))
    V[:, m.idx_theta] = [0.6, -0.72] + 1e-3 * rng.standard_normal((batch, 2))
    V[:, m.idx_u] = 1e-4 * rng.standard_normal((batch, 2 * n_modes))
    V[:, m.idx_du] = 1e-3 * rng.standard_normal((batch, 2 * n_modes))
    if batch == 1:
        V = V[0]
    f = np.array([0.05, -0.02])
    fk = m._fk
    paths = {"numba": fk, "numpy": None} if fast else {"numpy": None}
    wall = {p: np.empty(reps) for p in paths}
    cpu = {p: np.empty(reps) for p in paths}
    for k in paths.values():
        m._fk = k
        for _ in range(50):
            m.step(V, f)
    block = 50  # interleaved in blocks, so that both paths see the same background load
    for i0 in range(0, reps, block):
        for p, k in paths.items():
            m._fk = k
            for i in range(i0, min(i0 + block, reps)):
                t0, c0 = time.perf_counter_ns(), time.process_time_ns()
                m.step(V, f)
                wall[p][i], cpu[p][i] = time.perf_counter_ns() - t0, time.process_time_ns() - c0
    m._fk = fk
    kernel = "modal" if m._mkernel is not None else "block"
    for p in paths:
        w, c = wall[p] / 1e3, cpu[p] / 1e3
        name = "numba" if p == "numba" else f"numpy, {kernel} kernel"
        print(
            f"model.step N={n_modes} batch={batch} ({name}): median {np.median(w):.1f} us, "
            f"p99 {np.percentile(w, 99):.1f} us wall; CPU median {np.median(c):.1f} us"
        )


def bench_compile(n_modes: int) -> None:
    """Print the first-call cost of the compiled path in fresh processes: empty cache vs cache on disk."""
    code = (
        "import time, numpy as np\n"
        "from flexarm_sim.core.model import FlexArmModel\n"
        "from flexarm_sim.core.params import load_params\n"
        f"m = FlexArmModel(load_params(), {n_modes})\n"
        "t0 = time.perf_counter(); m.step(np.zeros(m.n_state)); t1 = time.perf_counter()\n"
        "m.warmup(); t2 = time.perf_counter()\n"
        "print(f'{t1 - t0:.2f} {t2 - t1:.2f}')\n"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT / "flexarm_sim"), os.environ.get("PYTHONPATH", "")]),
    }
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for label in ("empty cache (compile)", "cache on disk (load)"):
            r = subprocess.run(
                [sys.executable, "-c", code],
                env={**env, "NUMBA_CACHE_DIR": tmp},
                capture_output=True,
                text=True,
            )
            if r.returncode != 0:
                print(f"compile N={n_modes}: failed: {r.stderr.strip().splitlines()[-1:]}")
                return
            step_s, rest_s = r.stdout.split()
            rows.append(f"{label}: first model.step {step_s} s (+ rhs kernel {rest_s} s)")
    print(f"compiled path N={n_modes}, fresh process: " + "; ".join(rows))


def bench_energy() -> None:
    """Print the relative energy drift of the undamped, unforced arm over 10 s at 1 ms and 0.25 ms."""
    m = FlexArmModel(load_params(overrides={"kelvin_voigt_damping": 0.0}), 2)
    cases = {
        "joints turning (1, -1.5) rad/s, 0.1 mm first-mode deflections": m.state(
            theta=(0.6, -0.72), dtheta=(1.0, -1.5), u=[1e-4, 0, 1e-4, 0]
        ),
        "at rest, 1 mm first-mode deflections (energy in the flexible modes)": m.state(
            theta=(0.6, -0.72), u=[1e-3, 0, 1e-3, 0]
        ),
    }
    V0 = np.stack(list(cases.values()))
    for dt in (1e-3, 2.5e-4):
        V, E0, worst = V0.copy(), m.energy(V0), np.zeros(len(cases))
        for _ in range(round(10.0 / dt)):
            V = m.step(V, None, dt=dt)
            worst = np.maximum(worst, np.abs(m.energy(V) / E0 - 1))
        for name, w in zip(cases, worst, strict=True):
            print(f"energy drift 10 s, dt = {dt * 1e3:g} ms, {name}: max |E/E0 - 1| = {w:.2e}")


def main() -> int:
    """Run the benchmarks and print their figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per plant run")
    ap.add_argument("--reps", type=int, default=2000, help="timed model.step calls per case")
    ap.add_argument("--energy", action="store_true", help="also print the 10 s energy drift (slow)")
    args = ap.parse_args()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"flexarm_sim bench: {os.cpu_count()} CPUs, load average {load[0]:.2f} (timings are wall clock)")
    m2 = FlexArmModel(load_params(), 2)
    print(f"natural frequencies N=2 (Hz): free joints {np.round(m2.natural_frequencies(), 2)}, ", end="")
    print(f"locked joints {np.round(m2.natural_frequencies(locked_joints=True), 2)}")
    for n in (2, 6):
        bench_plant(n, args.seconds)
    for n in (2, 4):
        bench_compile(n)
    for n, b in ((2, 25), (2, 1), (4, 25), (4, 41), (4, 1)):
        bench_step(n, b, args.reps)
    if args.energy:
        bench_energy()
    return 0


if __name__ == "__main__":
    sys.exit(main())
