# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of one UKF step (predict + update + both detectors) against stock filterpy.

For N = 2 and N = 4 modes: records a closed-loop flexarm_sim Plant run (PD on
the estimate, one collision), replays the same y(k), f(k−1) through

* the project's ``FlexArmUKF`` with its default ``implementation="compiled"`` (the whole
  predict + update in numba, ``core/ukf_compiled.py``),
* the same with ``implementation="python"`` (numpy/filterpy machinery, all 2n+1 sigma
  points in one batched ``model.step``: the previous default),
* stock filterpy (``UnscentedKalmanFilter`` + ``JulierSigmaPoints``, per-point ``fx = model.step``),

prints median and p99 of the step time of each, the ratios, the largest relative and
absolute differences of v̂ and P from stock filterpy, where the time goes (the model's
``step``/``rhs`` cost per call) and the compiled filter's first-use compile/load time.
Targets: issue #4, N = 2 median ≤ 100 µs on the 2-core machines, ≥ 10× stock filterpy;
issue #13 (compiled step), N = 2 median ≤ 25 µs and ≥ 12× stock filterpy, same results
to 1e-9. No pass/fail: figures only.

``--compile-time``: also time the first use in fresh processes, with an empty numba cache
(what a fresh clone pays once) and then from that cache.

``--long K``: additionally run K closed-loop steps (plant + filter, N = 2) and
report NaNs and covariance repairs (the cheap stand-in for the 10⁶-step check).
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
for sub in ("flexarm_sim", "flexarm_estimator"):
    p = str(ROOT / sub)
    if p not in sys.path:
        sys.path.insert(0, p)

from filterpy.kalman import JulierSigmaPoints, UnscentedKalmanFilter  # noqa: E402
from flexarm_estimator.core import ukf_compiled  # noqa: E402
from flexarm_estimator.core.detectors import CollisionMonitor  # noqa: E402
from flexarm_estimator.core.ukf import FlexArmUKF  # noqa: E402
from flexarm_sim.core.model import FlexArmModel  # noqa: E402
from flexarm_sim.core.params import load_params  # noqa: E402
from flexarm_sim.core.simulation import Impulse, Plant  # noqa: E402

REST = (0.60, -0.72)


def p0(model) -> np.ndarray:
    """P0 of config/ukf.yaml."""
    N = model.n_modes
    return np.diag(np.r_[np.full(2 * N, 1e-6), np.full(2 * N, 1e-8), 1e-6, 1e-6, 1e-6, 1e-6])


def pd(x: np.ndarray) -> np.ndarray:
    """Joint PD holding the rest pose (torque from the estimate)."""
    return 2.0 * (np.asarray(REST) - x[-2:]) - 0.2 * x[-4:-2]


def record(model, K: int, seed: int = 0, collision_k: int | None = None):
    """Closed-loop run (plant + our UKF + PD); returns y(k), f(k) (applied over [t_k, t_{k+1}))."""
    plant = Plant(model, seed=seed, process_noise=True, observation_noise=True)
    v0 = model.state(theta=REST)
    plant.reset(v0)
    if collision_k is not None:
        plant.schedule(Impulse(link=1, position=0.15, time=collision_k * model.dt, impulse=0.1))
    ukf = FlexArmUKF(model, v0=v0, P0=p0(model))
    ys, fs = np.empty((K, 4)), np.empty((K, 2))
    f = None
    for k in range(K):
        ys[k] = plant.measure()
        res = ukf.step(ys[k], f)
        f = pd(res.x)
        fs[k] = f
        plant.step(f)
    return ys, fs


def time_ours(model, ys, fs, repeats: int = 1, implementation: str = "compiled"):
    """Per-step times (µs) of FlexArmUKF step + both detectors, and the estimates."""
    times = []
    xs, Ps = [], []
    for rep in range(repeats):
        ukf = FlexArmUKF(model, v0=model.state(theta=REST), P0=p0(model), implementation=implementation)
        mon = CollisionMonitor(method="paper", dt=model.dt)
        for k in range(len(ys)):
            t0 = time.perf_counter_ns()
            res = ukf.step(ys[k], fs[k - 1] if k else None)
            mon(res.r, res.nis)
            t1 = time.perf_counter_ns()
            if k:
                times.append((t1 - t0) * 1e-3)
            if rep == 0:
                xs.append(res.x)
                Ps.append(res.P)
    return np.array(times), np.array(xs), np.array(Ps)


def time_stock(model, ys, fs):
    """Per-step times (µs) of stock filterpy (per-point fx) + the same detectors, and its estimates."""
    ukf = UnscentedKalmanFilter(
        dim_x=model.n_state,
        dim_z=4,
        dt=model.dt,
        hx=lambda x: model.C @ x,
        fx=lambda x, dt, f: model.step(x, f),
        points=JulierSigmaPoints(model.n_state, kappa=0),
    )
    ukf.x = model.state(theta=REST)
    ukf.P = p0(model)
    ukf.Q = model.process_noise_cov()
    ukf.R = model.observation_noise_cov()
    mon = CollisionMonitor(method="paper", dt=model.dt)
    C = model.C
    times, xs, Ps = [], [], []
    for k in range(len(ys)):
        t0 = time.perf_counter_ns()
        if k:
            ukf.predict(f=fs[k - 1])
        else:
            ukf.sigmas_f = ukf.points_fn.sigma_points(ukf.x, ukf.P)
        ukf.update(ys[k])
        mu = ys[k] - C @ ukf.x
        mon(float(mu @ mu), float(ukf.y @ ukf.SI @ ukf.y))
        t1 = time.perf_counter_ns()
        if k:
            times.append((t1 - t0) * 1e-3)
        xs.append(ukf.x.copy())
        Ps.append(ukf.P.copy())
    return np.array(times), np.array(xs), np.array(Ps)


def per_call_us(fn, n: int) -> float:
    """Median wall time of one call of fn (µs) over n calls."""
    ts = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        ts.append(time.perf_counter_ns() - t0)
    return float(np.median(ts)) * 1e-3


def emit(**figures: float) -> None:
    """One ``BENCH_JSON {...}`` line: what ``bench/run_all.py --json`` collects."""
    import json

    print("BENCH_JSON " + json.dumps(figures), flush=True)


def bench_modes(N: int, K: int, K_stock: int) -> None:
    """Benchmark for N modes per link."""
    model = FlexArmModel(load_params(), n_modes=N)
    n = model.n_state
    k_col = K_stock // 2  # inside the window compared with stock filterpy
    ys, fs = record(model, K, collision_k=k_col)
    t_comp, x_comp, P_comp = time_ours(model, ys, fs, repeats=2)
    compile_s = ukf_compiled.compile_seconds(N)
    t_ours, x_ours, P_ours = time_ours(model, ys, fs, repeats=2, implementation="python")
    t_stock, x_stock, P_stock = time_stock(model, ys[:K_stock], fs[:K_stock])
    m = min(K_stock, len(x_ours))

    def diffs(xa, Pa):
        dx = np.max(np.abs(xa[:m] - x_stock[:m]), axis=1)
        dP = np.max(np.abs(Pa[:m] - P_stock[:m]), axis=(1, 2))
        rx = dx / np.max(np.abs(x_stock[:m]), axis=1)
        rP = dP / np.max(np.abs(P_stock[:m]), axis=(1, 2))
        return rx.max(), rP.max(), dx.max(), dP.max()

    med_c, p99_c = np.median(t_comp), np.quantile(t_comp, 0.99)
    med_o, p99_o = np.median(t_ours), np.quantile(t_ours, 0.99)
    med_s, p99_s = np.median(t_stock), np.quantile(t_stock, 0.99)
    # where the time goes
    ukf = FlexArmUKF(model, v0=model.state(theta=REST), P0=p0(model))
    ukf.step(ys[0])
    sig = ukf.sigma_points(ukf.x, ukf.P)
    f = fs[0]
    step_batch = per_call_us(lambda: model.step(sig, f), 500)
    rhs_batch = per_call_us(lambda: model.rhs(sig, f), 500)
    rhs_one = per_call_us(lambda: model.rhs(sig[0], f), 500)
    step_one = per_call_us(lambda: model.step(sig[0], f), 500)
    print(
        f"N = {N} (n = {n}, {2 * n + 1} sigma points), {len(t_comp)} steps compiled, "
        f"{len(t_ours)} steps python, {len(t_stock)} steps stock"
    )
    p10_c, p10_o, p10_s = np.quantile(t_comp, 0.1), np.quantile(t_ours, 0.1), np.quantile(t_stock, 0.1)
    print(f"  compiled (numba):  median {med_c:8.1f} us   p99 {p99_c:8.1f} us   (p10 {p10_c:.1f} us)")
    print(f"  python (batched):  median {med_o:8.1f} us   p99 {p99_o:8.1f} us   (p10 {p10_o:.1f} us)")
    print(f"  stock filterpy:    median {med_s:8.1f} us   p99 {p99_s:8.1f} us   (p10 {p10_s:.1f} us)")
    print(
        f"  speed-up (median): compiled {med_s / med_c:6.1f} x stock filterpy, "
        f"python {med_s / med_o:6.1f} x; compiled {med_o / med_c:.2f} x python"
    )
    if N == 2:  # the figures of issue #13 (bench/run_all.py --json)
        rx, rP, _, _ = diffs(x_comp, P_comp)
        emit(
            ukf_step_us_median=float(med_c),
            ukf_speedup_vs_filterpy=float(med_s / med_c),
            ukf_max_rel_diff_vs_filterpy=float(max(rx, rP)),
        )
    for name, (xa, Pa) in (("compiled", (x_comp, P_comp)), ("python", (x_ours, P_ours))):
        rx, rP, ax, aP = diffs(xa, Pa)
        print(
            f"  identical results ({name}): max rel. diff v {rx:.2e}, P {rP:.2e}; max abs. diff v {ax:.2e}, "
            f"P {aP:.2e} over {m} steps (collision at k={k_col})"
        )
    print(f"  compiled UKF first use in this process (compile or cache load + check): {compile_s:.2f} s")
    print(
        f"  model.step: {step_batch:7.1f} us per batched call of {2 * n + 1} points "
        f"({step_one:.1f} us for one point); "
        f"model.rhs: {rhs_batch:.1f} us batched, {rhs_one:.1f} us one point"
    )
    print(
        f"  filter overhead beside model.step: python {med_o - step_batch:7.1f} us "
        f"({100 * step_batch / med_o:.0f} % of its step is model.step), compiled {med_c - step_batch:.1f} us"
    )


def long_run(K: int) -> None:
    """K closed-loop steps (plant + UKF + PD, N = 2, one collision every 10 s): NaNs, repairs."""
    model = FlexArmModel(load_params(), n_modes=2)
    plant = Plant(model, seed=123, process_noise=True, observation_noise=True)
    v0 = model.state(theta=REST)
    plant.reset(v0)
    for j in range(1, int(K * model.dt / 10.0) + 1):
        plant.schedule(Impulse(link=1 + j % 2, position=0.15, time=10.0 * j - 5.0, impulse=0.1))
    ukf = FlexArmUKF(model, v0=v0, P0=p0(model))
    mon = CollisionMonitor(method="nis", dt=model.dt)
    f = None
    bad = 0
    events = 0
    t0 = time.monotonic()
    for _ in range(K):
        res = ukf.step(plant.measure(), f)
        events += mon(res.r, res.nis).event
        if not (np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.P))):
            bad += 1
        f = pd(res.x)
        plant.step(f)
    print(
        f"long run: {K} closed-loop steps in {time.monotonic() - t0:.0f} s, non-finite estimates: {bad}, "
        f"covariance repairs: {ukf.covariance_repairs}, numerical failures: {ukf.numerical_failures}, "
        f"nis events: {events} (collisions scheduled: {int(K * model.dt / 10.0)}), "
        f"min eig P: {np.linalg.eigvalsh(ukf.P).min():.3g}"
    )


_FIRST_USE = """
import sys, time
t0 = time.perf_counter()
sys.path[:0] = {paths!r}
from flexarm_estimator.core.ukf import FlexArmUKF
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params
m = FlexArmModel(load_params(), n_modes={N})
t1 = time.perf_counter()
m.warmup()
t2 = time.perf_counter()
FlexArmUKF(m)
t3 = time.perf_counter()
print(f"{{t1 - t0:.2f}} {{t2 - t1:.2f}} {{t3 - t2:.2f}}")
"""


def first_use(N: int) -> None:
    """First use in fresh processes: empty numba cache, then from it (NUMBA_CACHE_DIR = a temp folder)."""
    code = _FIRST_USE.format(paths=[str(ROOT / "flexarm_sim"), str(ROOT / "flexarm_estimator")], N=N)
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("empty numba cache", "from numba's cache"):
            out = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            ).stdout.split()
            imp, warm, ukf = (float(v) for v in out[-3:])
            print(
                f"  first use, N = {N}, {label}: import + model {imp:.2f} s, model.warmup() {warm:.2f} s, "
                f"FlexArmUKF() (compiled UKF kernels + check) {ukf:.2f} s"
            )


def main() -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps timed for our filter (per N)")
    ap.add_argument("--stock-steps", type=int, default=300, help="steps timed for stock filterpy")
    ap.add_argument("--modes", type=int, nargs="+", default=[2, 4])
    ap.add_argument("--long", type=int, default=0, help="also run this many closed-loop steps (NaN check)")
    ap.add_argument("--compile-time", action="store_true", help="also time the first use in fresh processes")
    a = ap.parse_args()
    print(
        f"python {sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    for N in a.modes:
        bench_modes(N, a.steps, min(a.stock_steps, a.steps))
    if a.compile_time:
        for N in a.modes:
            first_use(N)
    if a.long:
        long_run(a.long)
    return 0


if __name__ == "__main__":
    sys.exit(main())
