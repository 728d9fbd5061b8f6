# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 node ``plant``: the simulated flexible arm on the topic contract of docs/design.md.

Adapter only: the physics (model, RK4, noise, collisions) lives in
:mod:`flexarm_sim.core`; this node moves samples and commands between the core
``Plant`` and DDS.

Publishes every sample k (stamp t_k = k dt, integer nanoseconds):
``strain`` (y1, y2), ``potentiometer`` (theta1, theta2 = y3, y4; effort = the
torque applied over [t_{k-1}, t_k)), ``ground_truth`` and ``/clock`` (= t_k).
Subscribes ``torque_command``; serves ``inject_collision`` and, with
``autostart: false``, ``plant/start``.

Timing modes (parameter ``mode``):

* ``lockstep``: publish y(k), wait for the torque command stamped t_k, integrate
  to t_{k+1}, repeat. Deterministic for a seed; as fast as the graph answers. A
  command with another stamp is rejected and counted; no command within
  ``command_timeout`` s ends the node with exit code 3.
* ``realtime``: a thread steps on an absolute 1/dt wall-clock schedule
  (``time.monotonic_ns`` deadlines, no drift) and applies the newest valid
  command (zero-order hold). The command stamped t_j belongs to the step
  [t_{j+1}, t_{j+2}); it is *late* if it arrives after that step began, and a
  step that begins without it counts as *missing*.

Obstacle (parameters ``obstacle_*``, radius 0 = none): a fixed post in the arm's plane that any
point of either deflected link or the tool can run into; Hunt-Crossley normal force, see
:mod:`flexarm_sim.core.contact`. ``ground_truth.contact_force`` carries its force each sample.

Range of the model (:mod:`flexarm_sim.core.beam_range`): every sample ``ground_truth`` carries the
deflection ratio and bending stress of both beams. When a beam's deflection passes
``deflection_limit`` (ratio of l_i, default 0.30) or the state is not finite, the plant publishes
that sample, logs an error line starting with ``out of range:`` and ends with exit code 4: past it
the small-deflection model of eqs. (1)-(2) is no longer physics and the run is not evidence.

Exit codes: 0 after the last sample K = round(duration / dt) or on SIGINT/SIGTERM,
1 if the core fails otherwise, 2 for a bad parameter (the message names the key), 3 for a
lockstep command timeout, 4 when the state left the model's range (``out of range:``).
"""

from __future__ import annotations

import array
import dataclasses
import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from flexarm_msgs.msg import ArmState, Strain, TorqueCommand
from flexarm_msgs.srv import InjectCollision
from flexarm_sim.core.beam_range import DEFLECTION_LIMIT, BeamRange
from flexarm_sim.core.contact import Obstacle
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import ArmParams, ParameterError, load_params
from flexarm_sim.core.simulation import PROCESS_NOISE_STATES, ContactForce, Impulse, Plant
from flexarm_sim.ros_common import (
    DATA_QOS,
    DEFAULT_NAMESPACE,
    JOINT_NAMES,
    SERVICES,
    TOPICS,
    Throttle,
    dt_to_ns,
    finite_vector,
    run_node,
    stamp_to_ns,
)

EXIT_OK = 0
EXIT_SIMULATION_ERROR = 1
EXIT_BAD_PARAMETER = 2
EXIT_COMMAND_TIMEOUT = 3
EXIT_OUT_OF_RANGE = 4
MODES = ("lockstep", "realtime")

#: Defaults of the obstacle's contact law (stiffness, damping), as the core's Obstacle has them.
OBSTACLE_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Obstacle)}

#: Declared parameters and their defaults (also written out in config/plant.yaml; a test keeps them equal).
DEFAULTS: dict[str, Any] = {
    "mode": "lockstep",
    "dt": 0.001,
    "modes": 2,
    "duration": 3.0,
    "initial_theta1": 0.60,
    "initial_theta2": -0.72,
    "seed": 0,
    "process_noise": True,
    "process_noise_states": "rates",
    "observation_noise": True,
    "params_file": "",
    "collision_link": 0,
    "collision_position": 0.15,
    "collision_time": 1.0,
    "collision_impulse": 0.5,
    "contact_link": 0,
    "contact_position": 0.15,
    "contact_start": 1.0,
    "contact_end": 1.2,
    "contact_force": 2.0,
    "obstacle_x": 0.0,
    "obstacle_y": 0.0,
    "obstacle_radius": 0.0,
    "obstacle_stiffness": OBSTACLE_DEFAULTS["stiffness"],
    "obstacle_damping": OBSTACLE_DEFAULTS["damping"],
    "deflection_limit": DEFLECTION_LIMIT,
    "command_timeout": 2.0,
    "autostart": True,
    "min_subscribers": 1,
    "substeps": 1,
    "realtime_priority": 0,
}

#: Arm parameters the plant's own parameters already set (``dt``, ``modes``); not offered as ``arm.*``.
_ARM_KEYS_SET_ELSEWHERE = {"dt": "dt", "n_modes": "modes"}
ARM_PREFIX = "arm."


class ConfigError(ValueError):
    """A node parameter is invalid; the message starts with the parameter's name."""


@dataclass(frozen=True)
class PlantConfig:
    """Validated parameters of the plant node (see DEFAULTS and config/plant.yaml)."""

    mode: str
    dt: float
    modes: int
    duration: float
    initial_theta1: float
    initial_theta2: float
    seed: int
    process_noise: bool
    process_noise_states: str
    observation_noise: bool
    params_file: str
    collision_link: int
    collision_position: float
    collision_time: float
    collision_impulse: float
    contact_link: int
    contact_position: float
    contact_start: float
    contact_end: float
    contact_force: float
    obstacle_x: float
    obstacle_y: float
    obstacle_radius: float
    obstacle_stiffness: float
    obstacle_damping: float
    deflection_limit: float
    command_timeout: float
    autostart: bool
    min_subscribers: int
    substeps: int
    realtime_priority: int
    arm_overrides: dict[str, Any]

    @property
    def dt_ns(self) -> int:
        """Sample period in integer nanoseconds."""
        return dt_to_ns(self.dt)

    @property
    def samples(self) -> int:
        """Index K of the last sample (samples k = 0..K)."""
        return int(round(self.duration / self.dt))


# --- parameter checks ---------------------------------------------------------


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{key}: must be a finite number, got {value!r}")
    return float(value)


def _integer(key: str, value: Any, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{key}: must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(f"{key}: must be {rng}, got {value!r}")
    return int(value)


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{key}: must be true or false, got {value!r}")
    return value


def _string(key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{key}: must be a string, got {value!r}")
    return value


def _choice(key: str, value: Any, allowed: Sequence[str]) -> str:
    value = _string(key, value)
    if value not in allowed:
        raise ConfigError(f"{key}: must be one of {', '.join(allowed)}, got {value!r}")
    return value


def check_config(values: dict[str, Any], arm_overrides: dict[str, Any] | None = None) -> PlantConfig:
    """Validate raw parameter values (DEFAULTS keys); raise ConfigError naming the key at fault."""
    v = dict(DEFAULTS)
    v.update(values)
    mode = _string("mode", v["mode"])
    if mode not in MODES:
        raise ConfigError(f"mode: must be one of {', '.join(MODES)}, got {mode!r}")
    dt = _number("dt", v["dt"])
    if not 1e-6 <= dt <= 0.1:
        raise ConfigError(f"dt: must be a sample period in [1e-6, 0.1] s, got {dt}")
    duration = _number("duration", v["duration"])
    if duration < dt:
        raise ConfigError(f"duration: must be at least one sample period dt = {dt} s, got {duration}")
    ratio = duration / dt
    if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ConfigError(f"duration: must be a whole number of samples of dt = {dt} s, got {duration}")
    out = dict(
        mode=mode,
        dt=dt,
        modes=_integer("modes", v["modes"], 1, 12),
        duration=duration,
        initial_theta1=_number("initial_theta1", v["initial_theta1"]),
        initial_theta2=_number("initial_theta2", v["initial_theta2"]),
        seed=_integer("seed", v["seed"], 0),
        process_noise=_boolean("process_noise", v["process_noise"]),
        process_noise_states=_choice("process_noise_states", v["process_noise_states"], PROCESS_NOISE_STATES),
        observation_noise=_boolean("observation_noise", v["observation_noise"]),
        params_file=_string("params_file", v["params_file"]),
        collision_link=_integer("collision_link", v["collision_link"], 0, 2),
        collision_position=_number("collision_position", v["collision_position"]),
        collision_time=_number("collision_time", v["collision_time"]),
        collision_impulse=_number("collision_impulse", v["collision_impulse"]),
        contact_link=_integer("contact_link", v["contact_link"], 0, 2),
        contact_position=_number("contact_position", v["contact_position"]),
        contact_start=_number("contact_start", v["contact_start"]),
        contact_end=_number("contact_end", v["contact_end"]),
        contact_force=_number("contact_force", v["contact_force"]),
        obstacle_x=_number("obstacle_x", v["obstacle_x"]),
        obstacle_y=_number("obstacle_y", v["obstacle_y"]),
        obstacle_radius=_number("obstacle_radius", v["obstacle_radius"]),
        obstacle_stiffness=_number("obstacle_stiffness", v["obstacle_stiffness"]),
        obstacle_damping=_number("obstacle_damping", v["obstacle_damping"]),
        deflection_limit=_number("deflection_limit", v["deflection_limit"]),
        command_timeout=_number("command_timeout", v["command_timeout"]),
        autostart=_boolean("autostart", v["autostart"]),
        min_subscribers=_integer("min_subscribers", v["min_subscribers"], 0),
        substeps=_integer("substeps", v["substeps"], 1, 1000),
        realtime_priority=_integer("realtime_priority", v["realtime_priority"], 0, 99),
        arm_overrides=dict(arm_overrides or {}),
    )
    if out["obstacle_radius"] < 0:
        raise ConfigError(f"obstacle_radius: must be >= 0 m (0 = no obstacle), got {out['obstacle_radius']}")
    if out["obstacle_radius"] > 0:
        try:
            Obstacle(
                x=out["obstacle_x"],
                y=out["obstacle_y"],
                radius=out["obstacle_radius"],
                stiffness=out["obstacle_stiffness"],
                damping=out["obstacle_damping"],
            )
        except ValueError as exc:
            raise ConfigError(f"obstacle_{exc}") from None
    if not 0.0 < out["deflection_limit"] <= 1.0:
        raise ConfigError(
            f"deflection_limit: must be a ratio of the beam length in (0, 1], got {out['deflection_limit']}"
        )
    if out["command_timeout"] <= 0:
        raise ConfigError(f"command_timeout: must be > 0 s, got {out['command_timeout']}")
    if out["collision_link"]:
        if out["collision_time"] < 0 or out["collision_time"] > duration:
            raise ConfigError(
                f"collision_time: must be in [0, duration = {duration}] s, got {out['collision_time']}"
            )
    if out["contact_link"]:
        if out["contact_start"] < 0:
            raise ConfigError(f"contact_start: must be >= 0 s, got {out['contact_start']}")
        if out["contact_end"] <= out["contact_start"]:
            raise ConfigError(
                f"contact_end: must be after contact_start = {out['contact_start']} s, "
                f"got {out['contact_end']}"
            )
    return PlantConfig(**out)


def link_reach(params: ArmParams, link: int) -> float:
    """Largest contact position x on ``link`` (m from its hub): L_i = l_i + h_i (beam and rigid tip unit)."""
    return float(params.rigid_length1 if link == 1 else params.rigid_length2)


def check_position(key: str, params: ArmParams, link: int, x: float) -> None:
    """Raise ConfigError unless 0 < x <= L_link."""
    reach = link_reach(params, link)
    if not 0.0 < x <= reach:
        raise ConfigError(f"{key}: must be in (0, {reach:g}] m on link {link}, got {x}")


# --- the node -------------------------------------------------------------------


class PlantNode(Node):
    """Simulator node: the core ``Plant`` behind the topic contract, lockstep or realtime."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("plant", **kwargs)
        self.done = False
        self.exit_code = EXIT_OK
        self._thread: threading.Thread | None = None
        self._halted = False  # out of range: no more steps, the node ends shortly
        self._stop = threading.Event()
        try:
            self.cfg = self._read_parameters()
            self._setup_core()
        except (ConfigError, ParameterError) as exc:
            self.get_logger().error(f"bad parameter: {exc}")
            self._end(EXIT_BAD_PARAMETER)
            return
        self._setup_ros()

    # --- configuration ---------------------------------------------------------

    def _read_parameters(self) -> PlantConfig:
        dyn = ParameterDescriptor(dynamic_typing=True)
        values = {}
        for name, default in DEFAULTS.items():
            values[name] = self.declare_parameter(name, default, dyn).value
        arm: dict[str, Any] = {}
        for f in dataclasses.fields(ArmParams):
            if f.name in _ARM_KEYS_SET_ELSEWHERE:
                continue
            p = self.declare_parameter(ARM_PREFIX + f.name, None, dyn)
            if p.value is not None:
                arm[f.name] = p.value
        unknown = sorted(set(getattr(self, "_parameter_overrides", {})) - set(self._parameters))
        if unknown:
            raise ConfigError(
                f"{unknown[0]}: unknown parameter of node plant (known: {', '.join(DEFAULTS)}, arm.*)"
            )
        return check_config(values, arm)

    def _setup_core(self) -> None:
        cfg = self.cfg
        overrides = dict(cfg.arm_overrides)
        overrides.update(dt=cfg.dt, n_modes=cfg.modes)
        try:
            self.params = load_params(cfg.params_file or None, overrides=overrides)
        except ParameterError as exc:
            key = getattr(exc, "key", "")
            if key in ("dt", "n_modes"):
                raise ConfigError(f"{_ARM_KEYS_SET_ELSEWHERE[key]}: {str(exc).split(': ', 1)[-1]}") from None
            if key == "file":
                raise ConfigError(f"params_file: {str(exc).split(': ', 1)[-1]}") from None
            raise ConfigError(f"{ARM_PREFIX}{exc}") from None
        self.model = FlexArmModel(self.params, n_modes=cfg.modes)
        # Compile (or load from cache) the core's fast kernels now, not in the first sample.
        warmup = getattr(self.model, "warmup", None)
        self.compiled_core = bool(warmup()) if callable(warmup) else False
        obstacles = ()
        if cfg.obstacle_radius > 0:
            obstacles = (
                Obstacle(
                    x=cfg.obstacle_x,
                    y=cfg.obstacle_y,
                    radius=cfg.obstacle_radius,
                    stiffness=cfg.obstacle_stiffness,
                    damping=cfg.obstacle_damping,
                ),
            )
        self.beam_range = BeamRange(self.model)
        # RK4 sub-steps: at least the stable number for this N (a plant with more modes than the
        # filter, e.g. N = 6, needs 2 at dt = 1 ms); the contact integrator adds its own when needed
        self.substeps = max(cfg.substeps, self.model.stable_substeps(cfg.dt))
        self.plant = Plant(
            self.model,
            seed=cfg.seed,
            process_noise=cfg.process_noise,
            observation_noise=cfg.observation_noise,
            substeps=self.substeps,
            process_noise_states=cfg.process_noise_states,
            obstacles=obstacles,
        )
        self.plant.reset(self.model.state(theta=(cfg.initial_theta1, cfg.initial_theta2)))
        if cfg.collision_link:
            check_position("collision_position", self.params, cfg.collision_link, cfg.collision_position)
            # t_c = 0 means the first step, as for the service
            t_c = cfg.collision_time if cfg.collision_time > 0 else cfg.dt
            self.plant.schedule(
                Impulse(
                    link=cfg.collision_link,
                    position=cfg.collision_position,
                    time=t_c,
                    impulse=cfg.collision_impulse,
                )
            )
        if cfg.contact_link:
            check_position("contact_position", self.params, cfg.contact_link, cfg.contact_position)
            self.plant.schedule(
                ContactForce(
                    link=cfg.contact_link,
                    position=cfg.contact_position,
                    start=cfg.contact_start,
                    end=cfg.contact_end,
                    force=cfg.contact_force,
                )
            )

    def _setup_ros(self) -> None:
        cfg = self.cfg
        self._dt_ns = cfg.dt_ns
        self._last_k = cfg.samples
        self._lockstep = cfg.mode == "lockstep"
        self._throttle = Throttle(1.0)
        # sample / command bookkeeping (realtime: shared with the loop thread under _cmd_lock)
        self._cmd_lock = threading.Lock()
        self._plant_lock = threading.Lock()
        self._started = False
        self._finishing = False
        self._k = 0  # index of the last published sample
        self._applied = np.zeros(2)  # torque over [t_{k-1}, t_k)
        self._latest = np.zeros(2)  # realtime: newest valid command (zero-order hold)
        self._latest_index = -1  # its sample index j (stamp t_j)
        self._current_step = -1  # realtime: index of the step the loop began last
        self.rejected = 0
        self.late = 0
        self.missing = 0
        self._wait_since = 0.0
        self._t_start = 0.0
        self._t_last = 0.0
        # Pre-allocated messages: all four share one stamp object (mutated per sample); array
        # fields are assigned per sample (rclpy copies them when it does not check fields).
        self._stamp = Time()
        self._strain = Strain()
        self._strain.header.stamp = self._stamp
        self._joint = JointState()
        self._joint.header.stamp = self._stamp
        self._joint.name = list(JOINT_NAMES)
        self._truth = ArmState()
        self._truth.header.stamp = self._stamp
        self._truth.modes = cfg.modes
        self._clock_msg = Clock()
        self._clock_msg.clock = self._stamp
        # publishers first (the sample topics), then the command path
        self._pub_strain = self.create_publisher(Strain, TOPICS["strain"], DATA_QOS)
        self._pub_joint = self.create_publisher(JointState, TOPICS["potentiometer"], DATA_QOS)
        self._pub_truth = self.create_publisher(ArmState, TOPICS["ground_truth"], DATA_QOS)
        self._pub_clock = self.create_publisher(Clock, "/clock", DATA_QOS)
        # raw: a malformed (e.g. truncated) command reaches us and is counted instead of dropped silently
        self._sub_cmd = self.create_subscription(
            TorqueCommand, TOPICS["torque_command"], self._on_command_raw, DATA_QOS, raw=True
        )
        self._srv_inject = self.create_service(InjectCollision, SERVICES["inject_collision"], self._on_inject)
        self._srv_start = None
        if not cfg.autostart:
            self._srv_start = self.create_service(Trigger, SERVICES["plant_start"], self._on_start)
        self._timer = self.create_timer(0.05, self._on_timer)
        self._waiting_logged = 0.0
        self._rt_lateness = np.zeros(self._last_k + 1)
        self.get_logger().info(
            f"{cfg.mode}, dt = {cfg.dt} s, K = {self._last_k} samples ({cfg.duration} s), N = {cfg.modes} "
            f"({self.substeps} RK4 sub-steps), "
            f"seed {cfg.seed}, noise process={cfg.process_noise} observation={cfg.observation_noise}, "
            f"core {'compiled' if self.compiled_core else 'numpy'}; "
            + (
                f"starts when {self.resolve_topic_name(TOPICS['torque_command'])} has a publisher and "
                f"{self.resolve_topic_name(TOPICS['strain'])} {cfg.min_subscribers} subscriber(s)"
                if cfg.autostart
                else f"waiting for {self.resolve_service_name(SERVICES['plant_start'])}"
            )
        )

    # --- start / end -------------------------------------------------------------

    def _ready(self) -> bool:
        return (
            self._sub_cmd.get_publisher_count() >= 1
            and self._pub_strain.get_subscription_count() >= self.cfg.min_subscribers
        )

    def _on_start(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self._started or self.done:
            resp.success = False
            resp.message = "already started" if not self.done else "finished"
            return resp
        self.start()
        resp.success = True
        resp.message = f"started ({self.cfg.mode}) at t_0 = 0, {self._last_k} samples"
        return resp

    def start(self) -> None:
        """Publish sample 0 and begin stepping (lockstep: wait for commands; realtime: start the loop)."""
        if self._started or self.done:
            return
        self._started = True
        self._t_start = time.monotonic()
        if self._lockstep:
            self._publish_sample(0, False)
            self._wait_since = time.monotonic()
        else:
            # The loop thread must get the GIL back quickly after its sleep: the default switch
            # interval (5 ms) would show up as 5 ms wake-up jitter whenever a callback runs.
            sys.setswitchinterval(2e-4)
            self._thread = threading.Thread(target=self._realtime_loop, name="plant_realtime", daemon=True)
            self._thread.start()

    def _end(self, code: int) -> None:
        self.exit_code = max(self.exit_code, code)
        self.done = True

    def _finish(self) -> None:
        """After the last sample (and its answer or a short grace): log the summary, end with 0."""
        wall = max(self._t_last - self._t_start, 1e-9)
        msg = (
            f"done: samples 0..{self._last_k} in {wall:.3f} s wall "
            f"({self._last_k / wall:.0f} samples/s); "
            f"commands rejected {self.rejected}, late {self.late}, missing {self.missing}"
        )
        if not self._lockstep:
            lat = self._rt_lateness * 1e6
            msg += (
                f"; wake-up lateness mean {lat.mean():.0f} us, p99 {np.percentile(lat, 99):.0f} us, "
                f"max {lat.max():.0f} us, overruns {int(np.sum(lat > self.cfg.dt * 1e6))}"
            )
        self.get_logger().info(msg)
        self._end(EXIT_OK)

    def close(self) -> None:
        """Stop the realtime thread (called by run_nodes before the node is destroyed)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _on_timer(self) -> None:
        if self.done or not self.context.ok():
            return  # (the EventsExecutor may still deliver a timer event after SIGINT/SIGTERM)
        try:
            self._check_progress()
        except InvalidHandle:
            if self.context.ok():
                raise

    def _check_progress(self) -> None:
        now = time.monotonic()
        if not self._started:
            if self.cfg.autostart and self._ready():
                self.start()
            elif now - self._waiting_logged > 10.0:
                if self._waiting_logged:
                    self.get_logger().info(
                        "still waiting to start: torque_command publishers "
                        f"{self._sub_cmd.get_publisher_count()}, "
                        f"strain subscribers {self._pub_strain.get_subscription_count()}"
                    )
                self._waiting_logged = now
            return
        if self._lockstep and now - self._wait_since > self.cfg.command_timeout:
            if self._finishing:  # the graph never answered the last sample: that is fine
                self._finish()
                return
            t_k = self._k * self.cfg.dt
            self.get_logger().error(
                f"no torque_command stamped t_k = {t_k:.6f} s (k = {self._k}) within command_timeout = "
                f"{self.cfg.command_timeout} s; is the controller running? "
                f"(rejected {self.rejected} commands so far)"
            )
            self._end(EXIT_COMMAND_TIMEOUT)

    # --- samples -------------------------------------------------------------------

    def _publish_sample(self, k: int, event: bool) -> None:
        """Publish y(k), potentiometer(k), ground_truth(k), /clock for the plant's current state."""
        t_ns = k * self._dt_ns
        self._stamp.sec = t_ns // 1_000_000_000
        self._stamp.nanosec = t_ns % 1_000_000_000
        y = self.plant.measure()
        f = self._applied
        self._strain.strain = y[:2]
        self._joint.position = array.array("d", y[2:4].tobytes())
        self._joint.effort = array.array("d", f.tobytes())
        self._pub_strain.publish(self._strain)
        self._pub_joint.publish(self._joint)
        self._k = k
        if k == self._last_k:
            self._t_last = time.monotonic()
        # off the critical path: the estimator already has its inputs
        v = self.plant.state
        self._truth.state = array.array("d", v.tobytes())
        tip = self.model.tip_position(v)
        self._truth.tip.x = float(tip[0])
        self._truth.tip.y = float(tip[1])
        self._truth.applied_torque = f
        self._truth.collision_applied = bool(event)
        ratio, stress = self.beam_range(v)
        self._truth.deflection_ratio = ratio
        self._truth.bending_stress = stress
        self._truth.contact_force = float(self.plant.contact_force)
        self._truth.rejected_commands = self.rejected
        self._truth.late_commands = self.late
        self._truth.missing_commands = self.missing
        self._pub_truth.publish(self._truth)
        self._pub_clock.publish(self._clock_msg)
        if ratio.max() > self.cfg.deflection_limit:
            i = int(np.argmax(ratio))
            self._out_of_range(
                f"beam {i + 1} deflection {100 * ratio[i]:.1f} % of l{i + 1} > deflection_limit "
                f"{100 * self.cfg.deflection_limit:.0f} % at t = {t_ns * 1e-9:.3f} s (k = {k}): the "
                f"small-deflection beam model no longer holds"
            )

    def _out_of_range(self, why: str) -> None:
        """Stop the run: the state left the range where the model is physics (exit code 4).

        Nothing is stepped or published after this; the node lingers 0.3 s before it ends so
        that the last sample (the one out of range) reaches the recorder and the other nodes.
        """
        if self.done or self._halted:
            return
        self._halted = True
        self.get_logger().error(f"out of range: {why}")
        self._stop.set()
        timer = threading.Timer(0.3, self._end, args=(EXIT_OUT_OF_RANGE,))
        timer.daemon = True
        timer.start()

    def _step(self, f: np.ndarray) -> bool | None:
        """Integrate one sample period with torque f; None (and the node ends, exit 1) if the core fails."""
        try:
            with self._plant_lock:
                return bool(self.plant.step(f))
        except FloatingPointError as exc:
            self._out_of_range(f"state not finite in the step from k = {self.plant.k} ({exc})")
            return None
        except ValueError as exc:
            self.get_logger().error(f"simulation failed in the step from k = {self.plant.k}: {exc}")
            self._end(EXIT_SIMULATION_ERROR)
            return None

    # --- commands ------------------------------------------------------------------

    def _reject(self, key: str, text: str) -> None:
        self.rejected += 1
        self._throttle(key, self.get_logger().warning, f"{text} (rejected {self.rejected} so far)")

    def _on_command_raw(self, data: bytes) -> None:
        if self.done or self._halted or not self.context.ok():
            return
        try:
            msg = deserialize_message(data, TorqueCommand)
        except Exception:  # noqa: BLE001 - any undecodable payload is bad input, never a crash
            self._reject("malformed", f"torque_command: malformed message ({len(data)} bytes) rejected")
            return
        f = finite_vector(msg.torque, 2)
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if f is None:
            self._reject(
                "nonfinite", f"torque_command: non-finite or wrong-size torque {msg.torque!r} rejected"
            )
            return
        if self._lockstep:
            self._on_command_lockstep(f, stamp_ns)
        else:
            self._on_command_realtime(f, stamp_ns)

    def _on_command_lockstep(self, f: np.ndarray, stamp_ns: int) -> None:
        if self.done:
            return
        expected = self._k * self._dt_ns
        if not self._started or stamp_ns != expected:
            self._reject(
                "stamp",
                f"torque_command stamped {stamp_ns * 1e-9:.9f} s rejected: "
                + (
                    f"waiting for t_k = {expected * 1e-9:.9f} s (k = {self._k})"
                    if self._started
                    else "not started"
                ),
            )
            return
        if self._finishing:  # the graph answered the last sample
            self._finish()
            return
        event = self._step(f)
        if event is None:
            return
        self._applied = f
        self._publish_sample(self._k + 1, event)
        self._wait_since = time.monotonic()
        if self._k >= self._last_k:
            self._finishing = True
            self._wait_since = time.monotonic() - max(0.0, self.cfg.command_timeout - 1.0)

    def _on_command_realtime(self, f: np.ndarray, stamp_ns: int) -> None:
        j, rem = divmod(stamp_ns, self._dt_ns)
        with self._cmd_lock:
            published = self._k if self._started else -1
            bad = rem != 0 or j < 0 or j > published
            if not bad:
                late = self._current_step >= j + 1  # its step [t_{j+1}, t_{j+2}) has begun without it
                if late:
                    self.late += 1
                if j > self._latest_index:
                    self._latest = f
                    self._latest_index = j
        if bad:
            self._reject(
                "stamp",
                f"torque_command stamped {stamp_ns * 1e-9:.9f} s rejected: not a published sample time "
                f"(last sample t_k = {published * self._dt_ns * 1e-9:.9f} s)",
            )
        elif late:
            self._throttle(
                "late",
                self.get_logger().warning,
                f"late torque_command for t_{j} (step {j + 1} began without it; {self.late} late so far)",
            )

    # --- realtime loop ------------------------------------------------------------

    def _realtime_loop(self) -> None:
        period = self._dt_ns
        self._raise_priority()
        t0 = time.monotonic_ns() + period  # the first deadline one period ahead: the thread is running
        k = 0
        event = False
        f = self._latest
        try:
            while not self._stop.is_set():
                deadline = t0 + k * period  # absolute schedule: lateness never accumulates
                now = time.monotonic_ns()
                if deadline > now:
                    time.sleep((deadline - now) * 1e-9)
                    now = time.monotonic_ns()
                self._rt_lateness[k] = (now - deadline) * 1e-9
                last = k >= self._last_k
                with self._cmd_lock:
                    # The torque of step k is chosen at its deadline, before y(k) goes out: a command
                    # computed from y(k) acts from t_{k+1} on (causal, as on hardware).
                    if not last:
                        self._current_step = k
                        if k >= 1 and self._latest_index != k - 1:
                            self.missing += 1
                        f = self._latest
                    self._k = k
                self._publish_sample(k, event)
                if last:
                    break
                event = self._step(f)
                if event is None:
                    return
                self._applied = f
                k += 1
            else:
                return
            self._stop.wait(0.25)  # linger a moment: the last samples reach slow subscribers
            if not self._stop.is_set():
                self._finish()
        except Exception as exc:  # noqa: BLE001 - context shut down under us (SIGINT) or a real bug
            if self._stop.is_set() or not self.context.ok():
                return
            self.get_logger().error(f"realtime loop failed at k = {k}: {exc!r}")
            self._end(1)

    def _raise_priority(self) -> None:
        """Run the loop thread under SCHED_FIFO at ``realtime_priority`` (0: leave it as it is)."""
        prio = self.cfg.realtime_priority
        if not prio:
            return
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(prio))
            self.get_logger().info(f"realtime loop thread runs SCHED_FIFO, priority {prio}")
        except (AttributeError, OSError) as exc:
            self.get_logger().warning(f"realtime_priority {prio} not granted ({exc}); normal scheduling")

    # --- collision injection ------------------------------------------------------

    def _on_inject(
        self, req: InjectCollision.Request, resp: InjectCollision.Response
    ) -> InjectCollision.Response:
        ok, text = self.inject(int(req.link), float(req.position), float(req.impulse), float(req.time))
        resp.success = ok
        resp.message = text
        if ok:
            self.get_logger().info(f"inject_collision: {text}")
        else:
            self._throttle("inject", self.get_logger().warning, f"inject_collision refused: {text}")
        return resp

    def inject(self, link: int, position: float, impulse: float, t_c: float) -> tuple[bool, str]:
        """Schedule an impulse (eq. 5); ``t_c`` = 0 means the next sample. Return (accepted, message)."""
        if self.done:
            return False, "the plant has finished"
        if link not in (1, 2):
            return False, f"link: must be 1 or 2, got {link}"
        reach = link_reach(self.params, link)
        if not (math.isfinite(position) and 0.0 < position <= reach):
            return False, f"position: must be in (0, {reach:g}] m on link {link}, got {position}"
        if not math.isfinite(impulse):
            return False, f"impulse: must be a finite number of N s, got {impulse}"
        if not math.isfinite(t_c) or t_c < 0:
            return False, f"time: must be >= 0 s (0 = next sample), got {t_c}"
        with self._plant_lock:
            k_now = int(self.plant.k)  # the next step integrates (t_k, t_{k+1}]
            if t_c == 0:
                t_ns = (k_now + 1) * self._dt_ns
            else:
                t_ns = int(round(t_c * 1e9))
                if t_ns <= k_now * self._dt_ns:
                    return False, (
                        f"time: t_c = {t_c} s is not after the plant's current time t_k = "
                        f"{k_now * self._dt_ns * 1e-9:.6f} s (k = {k_now})"
                    )
            if t_ns > self._last_k * self._dt_ns:
                return (
                    False,
                    f"time: t_c = {t_ns * 1e-9} s is after the end of the run ({self.cfg.duration} s)",
                )
            try:
                self.plant.schedule(Impulse(link=link, position=position, time=t_ns * 1e-9, impulse=impulse))
            except ValueError as exc:
                return False, str(exc)
        k_hit = -(-t_ns // self._dt_ns)
        return True, (
            f"impulse {impulse} N s on link {link} at x = {position} m, t_c = {t_ns * 1e-9:.6f} s "
            f"(in the step ending at sample {k_hit})"
        )


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run flexarm_sim plant``; returns the process exit code."""
    return run_node(PlantNode, args=args)
