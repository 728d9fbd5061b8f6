# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Controller benchmark (issue #5): time of one control-law evaluation.

Prints the median and p99 of ``TipController.step`` (reference of eq. 56 with the
quintic law, IK of eqs. 37-40 with the analytic joint rates, v_e of eq. 41, tip
position of the estimate, sigma and f of eqs. 52-53, saturation), and, as a
breakdown, of the reference computation alone and of the law (53) alone, for the
paper's configuration (N = 2) and for N = 4. Also the one-off design time
(linearisation, Riccati equation 47).
"""

from __future__ import annotations

import time

import numpy as np
from flexarm_controller.core.config import load_config
from flexarm_controller.core.controller import TipController
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params


def timeit_us(fn, n: int) -> np.ndarray:
    """Per-call wall times (microseconds) of ``n`` calls of ``fn(i)``."""
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn(i)
        out[i] = (time.perf_counter_ns() - t0) * 1e-3
    return out


def report(name: str, us: np.ndarray) -> None:
    """Print median / p99 / max of a sample of times."""
    print(
        f"{name:<44s} median {np.median(us):7.1f} us   p99 {np.percentile(us, 99):7.1f} us   "
        f"max {us.max():8.1f} us   (n = {us.size})"
    )


def bench(n_modes: int, n_calls: int = 20000) -> float:
    """Benchmark one model size; return the sample period (s)."""
    t0 = time.perf_counter()
    model = FlexArmModel(load_params(), n_modes=n_modes)
    ctrl = TipController(model, load_config({"modes": n_modes}))
    t_design = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    ts = (np.arange(n_calls) % 3000) * model.dt  # 0 .. 3 s, the paper's run
    vs = [ctrl.reference(t)[2] + 1e-3 * rng.standard_normal(model.n_state) for t in ts[:3000]]
    for i in range(200):  # warm-up
        ctrl.step(ts[i], vs[i])
    print(f"-- N = {n_modes} (state size {model.n_state}); model + design {t_design * 1e3:.1f} ms")
    step_us = timeit_us(lambda i: ctrl.step(ts[i], vs[i % 3000]), n_calls)
    report("TipController.step (reference + law)", step_us)
    report("  reference only (quintic + IK + rates)", timeit_us(lambda i: ctrl.reference(ts[i]), n_calls))
    v_e = vs[0] - ctrl.reference(ts[0])[2]
    report("  law (53) only", timeit_us(lambda i: ctrl.law(v_e), n_calls))
    return float(model.dt)


def main() -> None:
    """Run the benchmark for N = 2 (paper) and N = 4."""
    dt = 0.0
    for n_modes in (2, 4):
        dt = bench(n_modes)
    print(f"budget: one sample period is {dt * 1e6:.0f} us")


if __name__ == "__main__":
    main()
