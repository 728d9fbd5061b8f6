# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Refined isolation of an impact: the output-error fit over a window after the event, sample by sample.

The method is ``ImpactIsolator.refine``'s (isolation.py, module docstring): from the estimate
v̂(k_0 − 1 | k_0 − 1) just before the earliest onset k_0 = k_d − max_onset_lag, the model is
run open loop with the torques that were applied (y₀), and the sensitivity of that run to a jump
of each rate component at each onset sample k_a = k_0 .. k_d + 1 gives every hypothesis's
signature (its unit jump g_h times those columns, linear to first order); link, position,
impulse and onset are then fitted to y − y₀ by weighted least squares.

:class:`Refinement` does the open-loop runs as the samples arrive: one ``model.step`` of the
nominal state and one batched step of the sensitivity states per sample (about 40 µs here),
and the unit jumps of each onset in the samples after it is known; what is left for the sample
that completes the window is the fit (the loop container's 1 ms period: the whole fit at once
took 2.7 ms, 3.5-4.3 ms in a realtime run). ``ImpactIsolator.refine`` runs the same object over
a recorded history at once, so the result is the same number for number either way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Forward-difference step of the signatures' Jacobians (state units: m, rad, m/s, rad/s).
FD_STEP = 1e-6


class Refinement:
    """The open-loop runs of one event's refinement, advanced one sample at a time.

    Parameters
    ----------
    isolator : the ``ImpactIsolator`` (model, C, grids, ``unit_jumps``).
    start : the record (key, UpdateResult, torque) of sample k_0 − 1, whose v̂ starts the runs.
    event_offset : k_d − (k_0 − 1), the event's place after ``start``.
    samples : M, the samples k_0 .. k_d + window the fit will use.

    ``add(record_before, record)`` takes the samples k_0, k_0 + 1, … in order (``record_before``:
    the previous sample's record, whose torque was applied in between); ``finish(whiten)`` fits
    once M samples were added.
    """

    def __init__(self, isolator: Any, start: tuple, event_offset: int, samples: int) -> None:
        self.iso = isolator
        model = isolator.model
        self.model, self.C, self.vel = model, isolator.C, isolator._vel  # noqa: SLF001 - its own helper
        self.nv = len(self.vel)
        self.event_offset = int(event_offset)
        self.M = int(samples)
        # onsets k_a = k_0 .. min(k_d + 1, last sample): k_a − 1 is the last sample before the jump
        self.n_onsets = min(self.event_offset + 1, self.M)
        self.keys = [start[0]]
        self.xs = [np.asarray(start[1].x, dtype=float)]  # nominal run x₀(k_0 − 1), x₀(k_0), …
        self.ys: list[np.ndarray] = []  # measured y(k_0), … (ν + ŷ)
        self._basis = FD_STEP * np.eye(model.n_state)[self.vel]
        self.Y = np.zeros((self.n_onsets, self.nv, self.M, 4))  # C ∂x₀/∂v̇ per onset, rate axis, sample
        self._X = np.zeros((self.n_onsets * self.nv, model.n_state))
        self._mass: dict[int, np.ndarray] = {}  # M(x₀(k_a − 1)) per onset index
        self._jumps: dict[int, np.ndarray] = {}  # unit jumps of the coarse grid per onset index

    @property
    def complete(self) -> bool:
        """All M samples added: ``finish`` can fit."""
        return len(self.ys) >= self.M

    def add(self, before: tuple, record: tuple) -> None:
        """The step from the previous sample to ``record``'s (torque of ``before``), and its measurement."""
        p = len(self.ys)  # step p: sample k_0 + p
        if p >= self.M:
            raise ValueError("refinement: more samples than its window")
        model, nv, X, f = self.model, self.nv, self._X, before[2]
        xs = self.xs
        xs.append(np.asarray(model.step(xs[-1][None, :], f))[0])
        if p < self.n_onsets:  # onset k_a = k_0 + p starts from x₀(k_a − 1)
            X[p * nv : (p + 1) * nv] = xs[p] + self._basis
        live = min(p + 1, self.n_onsets) * nv
        X[:live] = model.step(X[:live], f)
        self.Y[: live // nv, :, p, :] = (((X[:live] - xs[p + 1]) / FD_STEP) @ self.C.T).reshape(-1, nv, 4)
        self.ys.append(record[1].innovation + record[1].y_pred)
        self.keys.append(record[0])
        # spread the onsets' unit jumps over the samples after they are known (x₀(k_a − 1))
        q = p - self.n_onsets
        if 0 <= q < self.n_onsets:
            self._coarse_jumps(q)

    def _mass_at(self, q: int) -> np.ndarray:
        if q not in self._mass:
            self._mass[q] = np.asarray(self.model.mass_matrix(self.xs[q]), dtype=float)
        return self._mass[q]

    def _coarse_jumps(self, q: int) -> np.ndarray:
        if q not in self._jumps:
            self._jumps[q] = self.iso.unit_jumps(self.xs[q], self.iso.refine_grid, self._mass_at(q))
        return self._jumps[q]

    def finish(self, whiten: np.ndarray) -> Any:
        """The fit (``ImpactIsolator.refine``): an ``Isolation`` with ``refined=True``."""
        from .isolation import Isolation

        if not self.complete:
            raise ValueError(f"refinement: {len(self.ys)} of {self.M} samples added")
        C, vel = self.C, self.vel
        b = ((np.array(self.ys) - np.array(self.xs[1:]) @ C.T) @ whiten.T).reshape(-1)  # whitened y − y₀
        Y = self.Y @ whiten.T

        def signatures(grid: list[tuple[int, float]], q: int) -> np.ndarray:
            """Whitened G (H, 4M) of a unit impulse on ``grid`` with onset index q (0 before it)."""
            if grid is self.iso.refine_grid:
                E = self._coarse_jumps(q)
            else:
                E = self.iso.unit_jumps(self.xs[q], grid, self._mass_at(q))
            return E[:, vel] @ Y[q].reshape(len(vel), -1)  # jumps at x₀(k_a − 1): rates only

        def fit(grid: list[tuple[int, float]], onsets: list[int], taus: list[tuple[int, float]]) -> tuple:
            """Best (gain, h, gains of its τ, its signatures, p, τ) over hypotheses and (p, τ)."""
            sigs = np.array([signatures(grid, q) for q in onsets])  # (P, H, 4M)
            # G = (1 − τ) G_p + τ G_{p+1} is linear in τ: its G·b and ‖G‖² from those of the G_p
            d = sigs @ b
            nn = np.einsum("phi,phi->ph", sigs, sigs)
            cross = np.zeros_like(nn)
            cross[:-1] = np.einsum("phi,phi->ph", sigs[:-1], sigs[1:])
            pi = np.array([p for p, _ in taus])
            nx = np.minimum(pi + 1, len(onsets) - 1)
            t = np.array([tau for _, tau in taus])[:, None]
            dd = (1.0 - t) * d[pi] + t * d[nx]
            gg = (1.0 - t) ** 2 * nn[pi] + 2.0 * t * (1.0 - t) * cross[pi] + t * t * nn[nx]
            gain = dd * dd / np.maximum(gg, 1e-300)  # drop of ‖b − s G‖² at the best s, (T, H)
            i, h = np.unravel_index(int(np.argmax(gain)), gain.shape)  # the first of equal ones
            p, tau = taus[i]
            Gm = sigs[p] if tau == 0.0 else (1.0 - tau) * sigs[p] + tau * sigs[p + 1]
            return float(gain[i, h]), int(h), gain[i], Gm, p, tau

        onsets = list(range(self.n_onsets))  # onset k_0 + q
        taus = [(0, 0.0)] + [(p, float(t)) for p in range(len(onsets) - 1) for t in np.linspace(0.1, 1.0, 10)]
        grid = self.iso.refine_grid
        links = np.array([g[0] for g in grid])
        g_h, h, gain, _, p, tau = fit(grid, onsets, taus)
        link = grid[h][0]
        other = float(gain[links != link].max())
        same = [g for g in grid if g[0] == link]
        j = same.index(grid[h])
        lo = same[j - 1][1] if j > 0 else 0.5 * same[0][1]
        hi = same[j + 1][1] if j + 1 < len(same) else same[j][1]
        fine = [(link, float(x)) for x in np.linspace(lo, hi, 9)]
        near = onsets[p : p + 2] if tau > 0.0 else [onsets[p]]
        g_h, h, gain, Gm, _, _ = fit(fine, near, [(0, tau if tau > 0.0 else 0.0)])
        x, G = fine[h][1], Gm[h]
        if 0 < h < len(fine) - 1:  # parabola through the neighbours' costs
            gl, gc, gr = gain[h - 1], gain[h], gain[h + 1]
            den = gl - 2.0 * gc + gr
            if den < 0.0:
                t = float(np.clip(0.5 * (gl - gr) / den, -0.5, 0.5))
                nb = h + 1 if t > 0 else h - 1
                x = x + abs(t) * (fine[nb][1] - x)
                G = (1.0 - abs(t)) * G + abs(t) * Gm[nb]
        s = float(G @ b / max(float(G @ G), 1e-300))
        # the impact at t_{k_a − 1} + τ Δt: v̂ of sample k_a first holds it (τ > 0); keys[q + 1] is k_0 + q
        onset_key = self.keys[onsets[p] + 1] if tau > 0.0 else self.keys[onsets[p]]
        return Isolation(
            link=link,
            position=float(x),
            impulse=s,
            onset=onset_key,
            llr=g_h,
            llr_other_link=other,
            refined=True,
            window=self.M - self.event_offset,
            onset_fraction=tau if tau > 0.0 else 1.0,
        )
