# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""When a collision began: a hinge fit of the strain innovations before its event (beyond the paper).

The hold point of eq. (54) is the tip at the collision time t_c. The paper's impulse shows in
the very sample after it, so the isolator (``isolation.py``) searches its onset over the last
few samples (``max_onset_lag``). A contact with a post is not an impulse: its force grows from
zero as the beam presses in, and the detector fires 5-120 ms after the first touch (measured,
``mismatch`` campaign, calibrated: p50 7 ms, p95 16 ms, grazing contacts later). An onset read
from the last 3 samples is then the tip at the detection, and the arm holds where it had pushed
on to: the 70 post runs held at p95 84 mm from the true first touch, 36 mm over the 30 that
stayed inside the model, and the holds grew with the delay.

Decision: at an event, the strain channels' innovations before it, whitened by their covariance
(the 2 × 2 block of P_yy, eq. 29), are fitted by a hinge per channel, z_i = a + b max(0, i − j)
(a level, then a ramp from sample j: a contact force growing from zero), least squares over
every j; the onset is the best j. The level a takes the filter's slowly varying model error (a
truth richer than the filter biases the strain innovations for tens of ms in one direction,
which a CUSUM of the raw innovations, tried first, took for the contact: impulse holds went from
p95 3.9 to 12 mm). The search runs over the last ``search`` samples; where the best j falls in the
first quarter of that window (the ramp began before it) it runs again over ``lookback`` samples.
An impulse is a jump, not a ramp: its best hinge is at its first sample (measured, N = 6 truth:
the isolator's onset ±1 on every hit tried; a tip-unit hit detected 5 ms late: within 3 samples
of the impact with the 60-sample search, 150 samples early with a 200-sample search at once).
Where the isolator gives an onset too the earlier of the two is used (``CollisionEstimator``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


def whitened(innovation: np.ndarray, S: np.ndarray, channels: tuple[int, int]) -> tuple[float, float] | None:
    """L⁻¹ ν of two channels, L the Cholesky factor of their 2 × 2 block of S; None if not positive."""
    i, j = channels
    a, b, d = float(S[i, i]), float(S[i, j]), float(S[j, j])
    if not a > 0.0:
        return None
    l11 = math.sqrt(a)
    l21 = b / l11
    r = d - l21 * l21
    if not r > 0.0:
        return None
    w1 = float(innovation[i]) / l11
    return w1, (float(innovation[j]) - l21 * w1) / math.sqrt(r)


def hinge_onset(z: np.ndarray) -> int:
    """Index j (0 .. n-2) of the best least-squares hinge z_i = a + b max(0, i - j), rows of z (n, m)."""
    z = np.asarray(z, dtype=float)
    n = len(z)
    i = np.arange(n, dtype=float)
    j = np.arange(n - 1, dtype=float)[:, None]
    h = np.maximum(0.0, i[None, :] - j)  # (J, n): the ramp of each candidate
    s1, sh, shh = float(n), h.sum(axis=1), (h * h).sum(axis=1)
    sz, shz = z.sum(axis=0), h @ z  # (m,), (J, m)
    det = s1 * shh - sh * sh
    det = np.where(det > 0.0, det, np.inf)
    # explained sum of squares of the 2-parameter fit per candidate and channel, summed over channels
    a = (shh[:, None] * sz[None, :] - sh[:, None] * shz) / det[:, None]
    b = (s1 * shz - sh[:, None] * sz[None, :]) / det[:, None]
    explained = (a * sz[None, :] + b * shz).sum(axis=1)
    return int(np.argmax(explained))


class OnsetTracker:
    """The last ``lookback`` whitened strain innovations and the hinge onset at an event.

    Parameters
    ----------
    search : samples of the first search (0: off, ``onset`` is always None).
    lookback : samples kept, and of the second search.
    """

    def __init__(self, search: int, lookback: int) -> None:
        if int(search) < 0 or (int(search) and int(search) < 4):
            raise ValueError(f"onset_search: must be 0 (off) or at least 4 samples, got {search}")
        if int(lookback) < max(4, int(search)):
            raise ValueError(f"onset_lookback: must be at least onset_search and 4 samples, got {lookback}")
        self.search = int(search)
        self._buf: deque[tuple[int, float, float]] = deque(maxlen=int(lookback))

    def reset(self) -> None:
        """Forget the samples (a filter restart or a gap: they are not consecutive)."""
        self._buf.clear()

    def update(self, t_ns: int, w: tuple[float, float] | None) -> None:
        """Take the whitened innovation ``w`` of the sample stamped ``t_ns`` (None: not usable)."""
        if not self.search:
            return
        if w is None or not (math.isfinite(w[0]) and math.isfinite(w[1])):
            self._buf.clear()  # the run is broken: no onset across it
            return
        self._buf.append((int(t_ns), float(w[0]), float(w[1])))

    def onset(self) -> int | None:
        """Stamp (ns) of the onset for an event at the last sample taken; None: off or too few samples."""
        n = len(self._buf)
        if not self.search or n < 4:
            return None
        buf = list(self._buf)
        z = np.array([(a, b) for _, a, b in buf])
        m = min(self.search, n)
        j = n - m + hinge_onset(z[n - m :])
        if m < n and j - (n - m) < m // 4:  # the ramp began before the first window: search all
            j = hinge_onset(z)
        return buf[j][0]
