# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The simulated arm as a driver: the core ``Plant`` (``plant_config.build_plant``) behind the interface.

``configure(params)`` takes the plant node's parameters (the keys of ``plant_config.DEFAULTS``
and ``arm.<key>`` overrides, or an already checked ``PlantConfig``) and builds the plant with
the scenario's collision, contact force and obstacle. ``read()`` is sample k = plant.k
(stamp k·dt, origin 0): y(k) = C v(k) + η(k) (eq. 16), one noise draw per sample, and the
torque applied over [t_{k-1}, t_k). ``write(t_k, f)`` integrates t_k -> t_{k+1} with f held
(RK4, events in (t_k, t_{k+1}], then w(k), :meth:`Plant.step`); the next ``read()`` is sample
k+1. Its time advances only when written (no clock of its own, timing rule T4/T5), so the
lockstep scheduler drives it as fast as the graph answers, and the realtime scheduler on
its wall-clock deadlines.

Beyond the interface, what only a simulator has: :meth:`SimDriver.truth` (the true state,
tip, collision flag, contact force, beam range of the current sample) and
:meth:`SimDriver.inject` (an impulse of eq. 5 at a later time, thread-safe against the
loop). A non-finite state after a step is :class:`OutOfRange`, any other failure of the
core :class:`DriverError`.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexarm_sim.core.simulation import Impulse
from flexarm_sim.hardware.interface import DriverError, HardwareInterface, OutOfRange, Sample
from flexarm_sim.plant_config import ARM_PREFIX, PlantConfig, PlantCore, build_plant, check_config, link_reach

__all__ = ["GroundTruth", "SimDriver", "config_from_parameters"]


def config_from_parameters(params: Mapping[str, Any]) -> PlantConfig:
    """Check plant parameters (``DEFAULTS`` keys and ``arm.<key>``); ConfigError names the key at fault."""
    values = {k: v for k, v in params.items() if not k.startswith(ARM_PREFIX)}
    arm = {k[len(ARM_PREFIX) :]: v for k, v in params.items() if k.startswith(ARM_PREFIX)}
    return check_config(values, arm)


@dataclass(frozen=True)
class GroundTruth:
    """What the simulator knows about sample k and hardware never tells (``flexarm_msgs/ArmState``).

    state : true v(k) (eq. 11); tip : tip position X, Y (m, eqs. 57-58); collision_applied : an
    impulse, contact force or obstacle acted in the step that ended at t_k; deflection_ratio,
    bending_stress : per beam (:mod:`flexarm_sim.core.beam_range`); contact_force : normal force
    of the obstacles on the arm at t_k (N).
    """

    state: NDArray[np.float64]
    tip: NDArray[np.float64]
    collision_applied: bool
    deflection_ratio: NDArray[np.float64]
    bending_stress: NDArray[np.float64]
    contact_force: float


class SimDriver(HardwareInterface):
    """The simulated flexible arm behind :class:`~flexarm_sim.hardware.interface.HardwareInterface`.

    warmup : compile (or load) the core's fast kernels in ``configure``, not in the first step.
    """

    def __init__(self, warmup: bool = True) -> None:
        super().__init__()
        self.warmup = warmup
        self.config: PlantConfig | None = None
        self.core: PlantCore | None = None
        self._lock = threading.Lock()  # the plant: the loop's step against inject() from a service
        self._applied = np.zeros(2)  # torque over [t_{k-1}, t_k)
        self._event = False  # an event acted in the step that ended at t_k

    # ------------------------------------------------------------- interface
    def on_configure(self, params: Mapping[str, Any] | PlantConfig) -> int:
        """Build the plant of the parameters (a checked ``PlantConfig`` is taken as it is)."""
        cfg = params if isinstance(params, PlantConfig) else config_from_parameters(params)
        self.core = build_plant(cfg, warmup=self.warmup)
        self.config = cfg
        return cfg.dt_ns

    def on_read(self) -> Sample:
        """Sample k = plant.k: stamp k·dt, y(k) (eq. 16), the torque applied over [t_{k-1}, t_k)."""
        plant = self._core().plant
        with self._lock:
            k = plant.k
            y = plant.measure()
        return Sample(k * self.dt_ns, y[:2], y[2:4], self._applied)

    def on_write(self, stamp_ns: int, torque: NDArray[np.float64]) -> None:
        """Integrate t_k -> t_{k+1} with ``torque`` held (zero-order hold; events of the step act in it)."""
        plant = self._core().plant
        with self._lock:
            k = plant.k
            try:
                event = bool(plant.step(torque))
            except FloatingPointError as exc:
                raise OutOfRange(f"state not finite in the step from k = {k} ({exc})") from None
            except ValueError as exc:
                raise DriverError(f"simulation failed in the step from k = {k}: {exc}") from None
        self._applied = torque
        self._event = event

    # --------------------------------------------------------- simulator only
    def _core(self) -> PlantCore:
        if self.core is None:
            raise DriverError("the simulator is not configured")
        return self.core

    @property
    def last_k(self) -> int:
        """Index K of the last sample of the run (samples k = 0..K, K = round(duration / dt))."""
        assert self.config is not None
        return self.config.samples

    def snapshot(self) -> tuple[NDArray[np.float64], bool, float]:
        """What :meth:`truth` needs of the current sample, taken cheaply (state copy, event, contact force).

        A loop that must write quickly takes this right after ``read`` and computes the truth
        (tip, beam range) after its ``write``, when the plant has moved on.
        """
        core = self._core()
        return core.plant.state.copy(), self._event, float(core.plant.contact_force)

    def truth(self, snapshot: tuple[NDArray[np.float64], bool, float] | None = None) -> GroundTruth:
        """Ground truth of the current sample (the one ``read`` returns next / returned last).

        ``snapshot``: of an earlier moment (:meth:`snapshot`) instead of now.
        """
        core = self._core()
        v, event, force = self.snapshot() if snapshot is None else snapshot
        ratio, stress = core.beam_range(v)
        return GroundTruth(
            state=v,
            tip=core.model.tip_position(v),
            collision_applied=event,
            deflection_ratio=ratio,
            bending_stress=stress,
            contact_force=force,
        )

    def inject(self, link: int, position: float, impulse: float, t_c: float) -> tuple[bool, str]:
        """Schedule an impulse (eq. 5); ``t_c`` = 0 means the next sample. Return (accepted, message)."""
        core, cfg = self._core(), self.config
        assert cfg is not None
        if link not in (1, 2):
            return False, f"link: must be 1 or 2, got {link}"
        reach = link_reach(core.params, link)
        if not (math.isfinite(position) and 0.0 < position <= reach):
            return False, f"position: must be in (0, {reach:g}] m on link {link}, got {position}"
        if not math.isfinite(impulse):
            return False, f"impulse: must be a finite number of N s, got {impulse}"
        if not math.isfinite(t_c) or t_c < 0:
            return False, f"time: must be >= 0 s (0 = next sample), got {t_c}"
        dt_ns = self.dt_ns
        with self._lock:
            k_now = int(core.plant.k)  # the next step integrates (t_k, t_{k+1}]
            if t_c == 0:
                t_ns = (k_now + 1) * dt_ns
            else:
                t_ns = int(round(t_c * 1e9))
                if t_ns <= k_now * dt_ns:
                    return False, (
                        f"time: t_c = {t_c} s is not after the plant's current time t_k = "
                        f"{k_now * dt_ns * 1e-9:.6f} s (k = {k_now})"
                    )
            if t_ns > cfg.samples * dt_ns:
                return False, f"time: t_c = {t_ns * 1e-9} s is after the end of the run ({cfg.duration} s)"
            try:
                core.plant.schedule(Impulse(link=link, position=position, time=t_ns * 1e-9, impulse=impulse))
            except ValueError as exc:
                return False, str(exc)
        k_hit = -(-t_ns // dt_ns)
        return True, (
            f"impulse {impulse} N s on link {link} at x = {position} m, t_c = {t_ns * 1e-9:.6f} s "
            f"(in the step ending at sample {k_hit})"
        )
