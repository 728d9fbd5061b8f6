# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A minimal sparse polynomial type and a batched evaluator for a fixed set of polynomials.

The equations of motion are written once as plain arithmetic on scalar
quantities (``model_terms.scalar_terms``). Run on numpy arrays they give the
reference values; run on :class:`Poly` variables they give polynomials whose
monomials and coefficients :class:`PolyKernel` turns into a few numpy calls per
batch (a product tree over the monomials, then one matrix product). This keeps
the per-call overhead of the right-hand side small for the UKF's 25 sigma points.
"""

from __future__ import annotations

import itertools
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
    """Evaluate fixed polynomials of n_vars variables on a batch: out = coef^T monomials(x) + const.

    Monomials live in the rows of one work buffer: rows 0..n_vars-1 hold the variables, and each
    further row is the product of two earlier rows. A monomial of degree d is split into parts of
    degrees ceil(d/2) and floor(d/2), so degree <= 2^L needs only L vectorised product steps.
    """

    def __init__(self, polys: Sequence[Poly], n_vars: int) -> None:
        self.n_out = len(polys)
        self.n_vars = n_vars
        needed: set[Monomial] = set()
        for p in polys:
            needed.update(k for k in p.terms if len(k) > 1)
        variables = {(i,) for i in range(n_vars)}
        closure = set(needed) | variables
        split: dict[Monomial, tuple[Monomial, Monomial]] = {}
        todo = sorted(needed, key=len)
        while todo:
            m = todo.pop()  # highest degree first
            if m in split:
                continue
            d, h = len(m), (len(m) + 1) // 2
            best: tuple[int, Monomial, Monomial] | None = None
            for idx in itertools.combinations(range(d), h):
                m1 = tuple(m[i] for i in idx)
                m2 = tuple(m[i] for i in range(d) if i not in idx)
                score = (m1 in closure) + (m2 in closure)
                if best is None or score > best[0]:
                    best = (score, m1, m2)
                if score == 2:
                    break
            assert best is not None
            split[m] = best[1:]
            new = [q for q in best[1:] if q not in closure and len(q) > 1]
            closure.update(best[1:])
            if new:
                todo.extend(new)
                todo.sort(key=len)
        # Rows: variables, then levels by degree range (1, 2], (2, 4], (4, 8], ...
        order: list[Monomial] = [(i,) for i in range(n_vars)]
        pos = {m: i for i, m in enumerate(order)}
        self._plan: list[tuple[NDArray[np.intp], NDArray[np.intp], int, int]] = []
        max_deg = max((len(m) for m in closure), default=1)
        lo_deg = 1
        while lo_deg < max_deg:
            hi_deg = 2 * lo_deg
            level = sorted(m for m in closure if lo_deg < len(m) <= hi_deg)
            start = len(order)
            for m in level:
                pos[m] = len(order)
                order.append(m)
            i1 = np.array([pos[split[m][0]] for m in level], dtype=np.intp)
            i2 = np.array([pos[split[m][1]] for m in level], dtype=np.intp)
            self._plan.append((i1, i2, start, len(order)))
            lo_deg = hi_deg
        self.coef = np.zeros((len(order), self.n_out))
        self.const = np.zeros(self.n_out)
        for j, p in enumerate(polys):
            for k, v in p.terms.items():
                if len(k) == 0:
                    self.const[j] += v
                else:
                    self.coef[pos[k], j] += v
        self.n_monomials = len(order)
        self._coef_t = np.ascontiguousarray(self.coef.T)
        self._const_col = self.const[:, None]
        self._has_const = bool(np.any(self.const != 0.0))

    def buffer(self, batch: int, dtype: type = float) -> NDArray:
        """Return an uninitialised (n_monomials, batch) work array; rows 0..n_vars-1 take the variables."""
        return np.empty((self.n_monomials, batch), dtype=dtype)

    def evaluate(self, buf: NDArray) -> NDArray:
        """Fill the monomial rows of buf (variables already in rows 0..n_vars-1); return (n_out, B)."""
        for i1, i2, lo, hi in self._plan:
            np.multiply(buf.take(i1, axis=0), buf.take(i2, axis=0), out=buf[lo:hi])
        out = self._coef_t @ buf
        if self._has_const:
            out += self._const_col
        return out

    def __call__(self, x: NDArray) -> NDArray:
        """Return the polynomial values for variables in rows, x of shape (n_vars, B): (n_out, B)."""
        buf = self.buffer(x.shape[1], x.dtype)
        buf[: self.n_vars] = x
        return self.evaluate(buf)
