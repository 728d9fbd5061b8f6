# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Sampled plant (truth model) with process / observation noise and collision events, and an offline loop.

Per sample k -> k+1 (design.md): the torque f(k) is held over [t_k, t_{k+1}) (zero-order hold),
the nonlinear model is integrated by classical RK4 (eqs. 15-17, proper RK4), events with a time
in (t_k, t_{k+1}] act inside that step (the step is split at the event time), and then
w(k) ~ N(0, W dt) is added to every state (G = I). The output y(k) = C v(k) + eta(k),
eta ~ N(0, V) (eq. 13/16). Times of events are compared on the integer sample grid
(round(t / dt) when t is on the grid), never by float equality, so an impulse at t_c = 1 s with
dt = 1 ms acts in the step that ends at k = 1000 and first shows in y(1001).

Fixed round posts (``Obstacle``, Hunt-Crossley contact of ``contact.py``) act as a state-dependent
generalized force g(v): in a step (or part of a split step) where a post can touch the arm, the
sample is integrated by ``ContactModel.step``: classical RK4 of dv/dt = F(v, f) + [M^-1 g(v)] with g
re-evaluated at every stage, in max(plant sub-steps, ``ContactModel.substeps``) sub-steps. Where no
post can touch within the step, the step is exactly the one without obstacles.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .contact import ContactModel, ContactResult, Obstacle
from .model import FlexArmModel

__all__ = ["ContactForce", "Impulse", "Obstacle", "Plant", "SimResult", "simulate"]

_GRID_TOL = 1e-9  # a time within 1e-9 samples of a grid point is on the grid


def _check_link(link: object) -> int:
    if isinstance(link, bool) or not isinstance(link, int | np.integer) or int(link) not in (1, 2):
        raise ValueError(f"link: must be 1 or 2, got {link!r}")
    return int(link)


def _check_real(name: str, value: object, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name}: must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    if positive and x <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {value!r}")
    if nonneg and x < 0.0:
        raise ValueError(f"{name}: must be >= 0, got {value!r}")
    return x


@dataclass(frozen=True)
class Impulse:
    """Collision impulse s0 (N s) transverse to link 1|2 at position x_c (m) at time t_c (s), eq. (5).

    The sign follows the link normal n_i = (-sin th_i, cos th_i).
    """

    link: int
    position: float
    time: float
    impulse: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "link", _check_link(self.link))
        object.__setattr__(self, "position", _check_real("position", self.position, positive=True))
        object.__setattr__(self, "time", _check_real("time", self.time, nonneg=True))
        object.__setattr__(self, "impulse", _check_real("impulse", self.impulse))


@dataclass(frozen=True)
class ContactForce:
    """Sustained transverse force (N) on link 1|2 at position x (m), active for start <= t < end (s).

    E.g. clamping against an obstacle; the sign follows the link normal n_i.
    """

    link: int
    position: float
    start: float
    end: float
    force: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "link", _check_link(self.link))
        object.__setattr__(self, "position", _check_real("position", self.position, positive=True))
        object.__setattr__(self, "start", _check_real("start", self.start, nonneg=True))
        object.__setattr__(self, "end", _check_real("end", self.end, nonneg=True))
        object.__setattr__(self, "force", _check_real("force", self.force))
        if self.end <= self.start:
            raise ValueError(f"end: must be after start = {self.start} s, got {self.end}")


Event = Impulse | ContactForce

#: Where the process noise enters the plant (see ``Plant``).
PROCESS_NOISE_STATES = ("all", "rates")


class Plant:
    """The simulated arm sampled at model.dt: truth state, noisy outputs, scheduled events.

    model : FlexArmModel; seed : seed of the numpy Generator (process and observation noise use
    independent streams of it); process_noise / observation_noise switch the noises;
    substeps : RK4 sub-steps per sample (None: the smallest stable number, model.stable_substeps()).
    process_noise_states : where w(k) ~ N(0, W dt) enters (design.md, "process noise"):
      ``"all"``: every state (G = I_{4N+4}), exactly the Q_d = W dt I that the UKF adds in eq. (26) —
      the filter's own model, used to test its consistency;
      ``"rates"``: only the rate states u̇_ik, θ̇_i — the physical reading of eq. (12), where the
      disturbance γ = [γ_ik, γ_θi] is a set of (modal and shaft) forces, which change velocities,
      never positions, directly. The plant node and the scenarios use it.
    obstacles : fixed round posts (``Obstacle``) the arm can run into (Hunt-Crossley contact,
      ``contact.ContactModel``); ``set_obstacles`` changes them, ``contact`` / ``contact_force``
      report the contact at the current state.
    """

    def __init__(
        self,
        model: FlexArmModel,
        seed: int = 0,
        process_noise: bool = True,
        observation_noise: bool = True,
        substeps: int | None = 1,
        process_noise_states: str = "all",
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        self.model = model
        if substeps is None:
            substeps = model.stable_substeps()
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.seed = seed
        self.process_noise = bool(process_noise)
        self.observation_noise = bool(observation_noise)
        if process_noise_states not in PROCESS_NOISE_STATES:
            raise ValueError(
                f"process_noise_states: must be one of {', '.join(PROCESS_NOISE_STATES)}, "
                f"got {process_noise_states!r}"
            )
        self.process_noise_states = process_noise_states
        w_std = math.sqrt(model.params.process_noise_intensity * model.dt)  # w ~ N(0, W dt)
        n2 = 2 * model.n_modes
        mask = np.ones(model.n_state)
        if (
            process_noise_states == "rates"
        ):  # state order of eq. (11): [du (2N), u (2N), dtheta (2), theta (2)]
            mask[n2 : 2 * n2] = 0.0
            mask[-2:] = 0.0
        self._w_scale = w_std * mask
        self._w_std = w_std
        self._v_std = math.sqrt(model.params.observation_noise)  # eta ~ N(0, V)
        self._contact: ContactModel | None = None
        self._contact_k = -1
        self._contact_at: ContactResult | None = None
        self.set_obstacles(obstacles)
        self.reset()

    def set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Replace the fixed posts (empty: none; then every step is the obstacle-free one)."""
        obs = tuple(obstacles)
        self._contact = ContactModel(self.model, obs) if obs else None
        z = np.zeros(self.model.n_q)
        z.setflags(write=False)
        self._no_contact = ContactResult(0.0, (), z, 0.0)
        self._contact_k = -1

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The fixed posts in the arm's plane."""
        return () if self._contact is None else self._contact.obstacles

    @property
    def contact(self) -> ContactResult:
        """Contact of the posts with the arm at the current state v(k) (forces, points, generalized force)."""
        if self._contact is None:
            return self._no_contact
        if self._contact_k != self._k or self._contact_at is None:
            self._contact_at = self._contact.evaluate(self._v)
            self._contact_k = self._k
        return self._contact_at

    @property
    def contact_force(self) -> float:
        """Total normal force of the posts on the arm at v(k) (N); 0.0 without contact."""
        return self.contact.force

    def reset(self, v0: ArrayLike | None = None, seed: int | None = None) -> None:
        """Set the state to v0 (default zeros), k = 0, clear events, restart the noise streams (seed)."""
        if seed is not None:
            self.seed = seed
        n = self.model.n_state
        v = np.zeros(n) if v0 is None else np.array(v0, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"v0: expected {n} finite values, got shape {np.shape(v0)}")
        self._v = v
        self._k = 0
        self._events: list[Event] = []
        self._quiet_until: float = math.inf  # steps k below it are event-free (``_first_step``)
        ss = np.random.SeedSequence(self.seed)
        proc, obs = ss.spawn(2)
        self._rng_w = np.random.default_rng(proc)
        self._rng_v = np.random.default_rng(obs)
        self._y: NDArray | None = None
        self._y_k = -1
        self._contact_k = -1

    @property
    def k(self) -> int:
        """Current sample index."""
        return self._k

    @property
    def t(self) -> float:
        """Current time t_k = k dt (s)."""
        return self._k * self.model.dt

    @property
    def state(self) -> NDArray[np.float64]:
        """Copy of the true state v(k) (eq. 11)."""
        return self._v.copy()

    @property
    def events(self) -> tuple[Event, ...]:
        """Events scheduled and not yet finished."""
        return tuple(self._events)

    def _grid(self, t: float) -> float:
        """Return t / dt, snapped to an integer when within tolerance of the grid."""
        r = t / self.model.dt
        return float(round(r)) if abs(r - round(r)) < _GRID_TOL else r

    def _first_step(self, event: Event) -> int:
        """First sample k whose step (k, k+1] the event can act in (its impulse, force or a cut).

        An impulse at r = t / dt (grid-snapped) acts in the step with k < r <= k+1; a contact force
        from s = start / dt acts (or cuts) in every step with s < k+1 (while it lasts). Steps before
        this one are exactly the event-free step, and no event finishes in them.
        """
        if isinstance(event, Impulse):
            return math.ceil(self._grid(event.time)) - 1
        return math.floor(self._grid(event.start))

    def schedule(self, event: Event) -> None:
        """Schedule an Impulse or a ContactForce; ValueError names the field at fault."""
        if not isinstance(event, Impulse | ContactForce):
            raise TypeError(f"event: expected Impulse or ContactForce, got {type(event).__name__}")
        m = self.model
        reach = m.L1 if event.link == 1 else m.L2
        if not event.position <= reach * (1 + 1e-12):
            raise ValueError(
                f"position: {event.position} m is outside (0, {reach:.6g}] m of link {event.link}"
            )
        if isinstance(event, Impulse):
            if self._grid(event.time) <= self._k:
                raise ValueError(f"time: {event.time} s is not after the current time t = {self.t} s")
        elif self._grid(event.end) <= self._k:
            raise ValueError(f"end: {event.end} s is not after the current time t = {self.t} s")
        self._events.append(event)
        self._quiet_until = min(self._quiet_until, self._first_step(event))

    def measure(self) -> NDArray[np.float64]:
        """y(k) = C v(k) + eta(k), eta ~ N(0, V) (eq. 16); one noise draw per sample (repeat calls agree)."""
        if self._y_k != self._k:
            y = self.model.observe(self._v)
            if self.observation_noise and self._v_std > 0.0:
                y = y + self._v_std * self._rng_v.standard_normal(4)
            self._y, self._y_k = y, self._k
        return self._y.copy()

    def step(self, f: ArrayLike) -> bool:
        """Integrate t_k -> t_{k+1} with torque f = (tau1, tau2) (N m) held; return True if an event acted.

        Impulses with time in (t_k, t_{k+1}] jump the velocities at their time (dq+ = dq + M^-1 J^T s0);
        contact forces act over the part of the step inside [start, end); obstacle contact is
        integrated where a post can touch (module docstring). Then w ~ N(0, W dt) is added.
        "Acted" includes an obstacle force that was non-zero at some RK4 stage of the step.
        """
        f = np.asarray(f, dtype=float).reshape(2)
        if not np.isfinite(f).all():
            raise ValueError(f"f: torques must be finite, got {f}")
        m, k = self.model, self._k
        cm = self._contact
        if k < self._quiet_until:  # the common sample: one RK4 step (compiled path), noise, no bookkeeping
            plan = None if cm is None else cm.plan(self._v, m.dt)
            if plan is None:
                v = m.step(self._v, f, dt=m.dt, substeps=self.substeps)
                return self._finish(v, k, False)
            n_sub = max(self.substeps, plan.substeps)
            v, acted = cm.step(self._v, f, m.dt, n_sub, pairs=plan.pairs)
            return self._finish(v, k, acted)
        # Split points inside (k, k+1] in units of samples.
        cuts: set[float] = {float(k + 1)}
        acted = False
        for ev in self._events:
            times = (ev.time,) if isinstance(ev, Impulse) else (ev.start, ev.end)
            for t in times:
                r = self._grid(t)
                if k < r < k + 1:
                    cuts.add(r)
        v = self._v
        s = float(k)
        for e in sorted(cuts):
            if e > s:
                mid = 0.5 * (s + e)
                ext = [
                    (ev.link, ev.position, ev.force)
                    for ev in self._events
                    if isinstance(ev, ContactForce) and self._grid(ev.start) <= mid < self._grid(ev.end)
                ]
                acted = acted or bool(ext)
                h = (e - s) * m.dt
                n_sub = max(1, math.ceil(self.substeps * (e - s) - 1e-9))
                plan = None if cm is None else cm.plan(v, h)
                if plan is None:
                    v = m.step(v, f, dt=h, substeps=n_sub, external=ext or None)
                else:
                    n_sub = max(n_sub, plan.substeps)
                    v, hit = cm.step(v, f, h, n_sub, external=ext or None, pairs=plan.pairs)
                    acted = acted or hit
                s = e
            for ev in self._events:
                if isinstance(ev, Impulse) and self._grid(ev.time) == e:
                    v = m.apply_impulse(v, ev.link, ev.position, ev.impulse)
                    acted = True
        self._events = [
            ev
            for ev in self._events
            if (isinstance(ev, Impulse) and self._grid(ev.time) > k + 1)
            or (isinstance(ev, ContactForce) and self._grid(ev.end) > k + 1)
        ]
        self._quiet_until = min((self._first_step(ev) for ev in self._events), default=math.inf)
        return self._finish(v, k, acted)

    def _finish(self, v: NDArray, k: int, acted: bool) -> bool:
        """Add w(k) ~ N(0, W dt) to the integrated state, advance to k + 1, check finiteness."""
        m = self.model
        if self.process_noise and self._w_std > 0.0:
            v = v + self._w_scale * self._rng_w.standard_normal(m.n_state)  # w(k) ~ N(0, W dt), G of eq. (12)
        self._v = v
        self._k = k + 1
        if not np.isfinite(v).all():
            raise FloatingPointError(
                f"state is not finite at k = {self._k}; RK4 unstable? use substeps >= {m.stable_substeps()}"
            )
        return acted


@dataclass
class SimResult:
    """Samples k = 0..K of an offline run: t (K+1,), v (K+1, n), y (K+1, 4), f (K+1, 2), tip (K+1, 2).

    event_flags[k] is True when an event acted in the step that ends at sample k (k >= 1).
    """

    t: NDArray[np.float64]
    v: NDArray[np.float64]
    y: NDArray[np.float64]
    f: NDArray[np.float64]
    tip: NDArray[np.float64]
    event_flags: NDArray[np.bool_]


def simulate(
    model: FlexArmModel,
    duration: float,
    v0: ArrayLike,
    controller: Callable[[int, float, NDArray[np.float64]], ArrayLike],
    events: Sequence[Event] = (),
    seed: int = 0,
    process_noise: bool = True,
    observation_noise: bool = True,
    substeps: int | None = 1,
    process_noise_states: str = "all",
    obstacles: Sequence[Obstacle] = (),
) -> SimResult:
    """Run the plant for duration (s) from v0 with f(k) = controller(k, t_k, y(k)) each sample.

    obstacles : fixed posts of the plant (``Plant``). Returns one row per sample k = 0..K,
    K = round(duration / dt). Reproducible for a seed.
    """
    dur = _check_real("duration", duration, nonneg=True)
    plant = Plant(model, seed, process_noise, observation_noise, substeps, process_noise_states, obstacles)
    plant.reset(v0)
    for ev in events:
        plant.schedule(ev)
    K = round(dur / model.dt)
    n = model.n_state
    t = np.arange(K + 1) * model.dt
    V = np.empty((K + 1, n))
    Y = np.empty((K + 1, 4))
    F = np.empty((K + 1, 2))
    flags = np.zeros(K + 1, dtype=bool)
    for k in range(K + 1):
        V[k] = plant.state
        Y[k] = plant.measure()
        F[k] = np.asarray(controller(k, plant.t, Y[k].copy()), dtype=float).reshape(2)
        if k < K:
            flags[k + 1] = plant.step(F[k])
    return SimResult(t=t, v=V, y=Y, f=F, tip=model.tip_position(V), event_flags=flags)
