# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A minimal sparse polynomial type and a batched evaluator for a fixed set of polynomials.

The equations of motion are written once as plain arithmetic on scalar
quantities (``model._scalar_terms``). Run on numpy arrays they give the
reference values; run on :class:`Poly` variables they give polynomials whose
monomials and coefficients :class:`PolyKernel` turns into a few numpy calls per
batch (a product tree over the monomials, then one matrix product). This keeps
the per-call overhead of the right-hand side small for the UKF's 25 sigma points.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Monomial = tuple[int, ...]


class Poly:
    """Sparse polynomial in numbered variables: {sorted tuple of variable indices: coefficient}."""

    __slots__ = ("terms",)

    def __init__(self, terms: dict[Monomial, float]) -> None:
        self.terms = {k: v for k, v in terms.items() if v != 0.0}

    @staticmethod
    def var(i: int) -> Poly:
        """Return the polynomial x_i."""
        return Poly({(i,): 1.0})

    @staticmethod
    def _of(o: Poly | float) -> Poly:
        return o if isinstance(o, Poly) else Poly({(): float(o)})

    def __add__(self, o: Poly | float) -> Poly:
        t = dict(self.terms)
        for k, v in Poly._of(o).terms.items():
            t[k] = t.get(k, 0.0) + v
        return Poly(t)

    __radd__ = __add__

    def __neg__(self) -> Poly:
        return Poly({k: -v for k, v in self.terms.items()})

    def __sub__(self, o: Poly | float) -> Poly:
        return self + (-Poly._of(o))

    def __rsub__(self, o: Poly | float) -> Poly:
        return Poly._of(o) - self

    def __mul__(self, o: Poly | float) -> Poly:
        o = Poly._of(o)
        t: dict[Monomial, float] = {}
        for k1, v1 in self.terms.items():
            for k2, v2 in o.terms.items():
                k = tuple(sorted(k1 + k2))
                t[k] = t.get(k, 0.0) + v1 * v2
        return Poly(t)

    __rmul__ = __mul__


class PolyKernel:
    """Evaluate fixed polynomials of n_vars variables on a batch: out = coef^T monomials(x) + const."""

    def __init__(self, polys: Sequence[Poly], n_vars: int) -> None:
        self.n_out = len(polys)
        monos: set[Monomial] = set()
        for p in polys:
            monos.update(k for k in p.terms if len(k) > 0)
        # Close under prefixes so every degree-d monomial is (degree d-1 prefix) * (last variable).
        closure = set(monos)
        for m in monos:
            for d in range(1, len(m)):
                closure.add(m[:d])
        closure.update((i,) for i in range(n_vars))
        max_deg = max(len(m) for m in closure)
        levels = [sorted(m for m in closure if len(m) == d) for d in range(1, max_deg + 1)]
        levels[0] = [(i,) for i in range(n_vars)]  # level 1 is the variables themselves, in order
        self._steps: list[tuple[NDArray[np.intp], NDArray[np.intp]]] = []
        pos = {m: i for i, m in enumerate(levels[0])}
        for d in range(1, max_deg):
            prev = {m: i for i, m in enumerate(levels[d - 1])}
            self._steps.append(
                (
                    np.array([prev[m[:-1]] for m in levels[d]], dtype=np.intp),
                    np.array([m[-1] for m in levels[d]], dtype=np.intp),
                )
            )
        order = [m for lv in levels for m in lv]
        pos = {m: i for i, m in enumerate(order)}
        self.coef = np.zeros((len(order), self.n_out))
        self.const = np.zeros(self.n_out)
        for j, p in enumerate(polys):
            for k, v in p.terms.items():
                if len(k) == 0:
                    self.const[j] += v
                else:
                    self.coef[pos[k], j] += v
        self.n_monomials = len(order)
        self.n_vars = n_vars
        # Evaluation plan over one buffer: level d rows = buf[start of level d-1 + prefix] * buf[var].
        starts = np.cumsum([0] + [len(lv) for lv in levels])
        self._plan = [
            (p + int(starts[d]), v, int(starts[d + 1]), int(starts[d + 2]))
            for d, (p, v) in enumerate(self._steps)
        ]
        self._coef_t = np.ascontiguousarray(self.coef.T)
        self._const_col = self.const[:, None]

    def buffer(self, batch: int, dtype: type = float) -> NDArray:
        """Return an uninitialised (n_monomials, batch) work array; rows 0..n_vars-1 take the variables."""
        return np.empty((self.n_monomials, batch), dtype=dtype)

    def evaluate(self, buf: NDArray) -> NDArray:
        """Fill the monomial rows of buf (variables already in rows 0..n_vars-1); return (n_out, B)."""
        for iprev, ivar, lo, hi in self._plan:
            np.multiply(buf.take(iprev, axis=0), buf.take(ivar, axis=0), out=buf[lo:hi])
        return self._coef_t @ buf + self._const_col

    def __call__(self, x: NDArray) -> NDArray:
        """Return the polynomial values for variables in rows, x of shape (n_vars, B): (n_out, B)."""
        buf = self.buffer(x.shape[1], x.dtype)
        buf[: self.n_vars] = x
        return self.evaluate(buf)
