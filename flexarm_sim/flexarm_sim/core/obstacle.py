# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A fixed round post and its Hunt-Crossley contact law; what the contact solver reports.

The law, F = k delta^n + lambda delta^n d(delta)/dt clipped at F >= 0, and how the solver
(:mod:`flexarm_sim.core.contact`) finds the penetration delta of a link are described there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from .params import ParameterError

__all__ = ["Contact", "ContactResult", "Obstacle", "finite_number"]


def finite_number(name: str, value: object) -> float:
    """``value`` as a finite float; ParameterError (a ValueError) with ``.key = name`` otherwise.

    Bools are not numbers.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(name, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(name, f"must be finite, got {value!r}")
    return x


@dataclass(frozen=True)
class Obstacle:
    """A fixed round post in the arm's plane with a Hunt-Crossley contact law.

    Attributes
    ----------
    x, y : float
        Centre of the post in the base frame O1XY (m).
    radius : float
        Post radius R (m), > 0. Default 0.01 (a 20 mm post).
    stiffness : float
        k of F = k delta^n + lambda delta^n delta_dot (N/m^n, N/m^1.5 for n = 1.5), > 0.
        Default 2e5 N/m^1.5: 6.3 N at 1 mm, 18 N at 2 mm, 33 N at 3 mm of penetration. As a
        Hertz constant k = (4/3) E* sqrt(R) with R = 1 cm it is E* = 1.5 MPa, a soft rubber
        sleeve (E ~ 1 MPa, Shore A ~ 35). The link's effective mass at a point is a few
        hundredths to a few tenths of a kg, so the paper's speeds (<~ 0.5 m/s) stop within
        a few mm (delta_max = (5 m_eff v^2 / 4 k)^(2/5): 2.9 mm at 0.3 kg and 0.5 m/s),
        i.e. inside a few mm of rubber on a rigid post.
    damping : float
        lambda (N s/m^(n+1), N s/m^2.5 for n = 1.5), >= 0 (0: elastic, energy-conserving contact).
        Default 3e5 = alpha k with alpha = lambda / k = 1.5 s/m. Hunt-Crossley (Marhefka-Orin
        lambda = (3/2) alpha_MO k, alpha_MO = (1 - e) / v_in) gives alpha = 3 (1 - e) / (2 v_in),
        i.e. a restitution e = 1 - (2/3) alpha v_in = 0.9 at 0.1 m/s, 0.7 at 0.3 m/s, 0.5 at
        0.5 m/s: rubber's range at these speeds.
    exponent : float
        n, >= 1 (default 1.5, Hertzian; n < 1 would make dF/d(delta) infinite at first touch).
    """

    x: float
    y: float
    radius: float = 0.01
    stiffness: float = 2.0e5
    damping: float = 3.0e5
    exponent: float = 1.5

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, finite_number(f.name, getattr(self, f.name)))
        if self.radius <= 0.0:
            raise ParameterError("radius", f"must be > 0, got {self.radius:g}")
        if self.stiffness <= 0.0:
            raise ParameterError("stiffness", f"must be > 0, got {self.stiffness:g}")
        if self.damping < 0.0:
            raise ParameterError("damping", f"must be >= 0, got {self.damping:g}")
        if self.exponent < 1.0:
            raise ParameterError("exponent", f"must be >= 1, got {self.exponent:g}")

    def normal_force(self, penetration: float, rate: float) -> float:
        """Hunt-Crossley force (N) at penetration delta (m) and rate delta_dot (m/s); 0 if delta <= 0."""
        if not penetration > 0.0:
            return 0.0
        dn = penetration**self.exponent
        return max(0.0, dn * (self.stiffness + self.damping * rate))  # F >= 0: no tensile force

    def potential(self, penetration: float) -> float:
        """Elastic energy k delta^(n+1) / (n+1) (J) stored at penetration delta (m); 0 if delta <= 0."""
        if not penetration > 0.0:
            return 0.0
        n = self.exponent
        return self.stiffness * penetration ** (n + 1.0) / (n + 1.0)


@dataclass(frozen=True)
class Contact:
    """One post touching one link (penetration > 0).

    obstacle : index into ``ContactModel.obstacles``; link : 1 or 2; x : closest material point,
    m from that link's hub (x > l_i: on the tip unit; x = L_2: the tool point); penetration
    delta (m) and its rate (m/s, > 0 approaching); force : normal force F >= 0 (N); point : the
    contact point r(x) (m, base frame); normal : unit normal n^ from the post to the arm.
    """

    obstacle: int
    link: int
    x: float
    penetration: float
    penetration_rate: float
    force: float
    point: tuple[float, float]
    normal: tuple[float, float]


@dataclass(frozen=True)
class ContactResult:
    """Contact state at one arm state v.

    force : total normal force sum F (N), 0.0 without contact; contacts : the touching pairs;
    generalized : generalized contact force g (n_q,) on q = (u1, u2, theta1, theta2) (N, N m),
    read-only; energy : elastic energy stored in the contacts, sum k delta^(n+1) / (n+1) (J).
    """

    force: float
    contacts: tuple[Contact, ...]
    generalized: NDArray[np.float64]
    energy: float
