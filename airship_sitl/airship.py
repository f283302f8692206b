"""One simulated airship: 6-DOF physics, its environment and its low-level control, in fixed steps.

Order within `step(reference)` (sim time t -> t + dt):
1. sample the wind at the current position and the body disturbance (held over the step);
2. the low-level controller turns the reference into thruster commands (held over the step);
3. one RK4 step of the compiled equations of motion (physics/dynamics.py);
4. t += dt, and a read-only VehicleState is published.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from airship_sitl.control import lowlevel as ll
from airship_sitl.control import wind_observer
from airship_sitl.control.lowlevel import LowLevelController, Measured
from airship_sitl.control.references import (CourseSpeedAltitude, HeadingSpeedAltitude, Idle,
                                             PositionTarget, Reference,
                                             VelocityTarget)
from airship_sitl.environment.paper_mode import NoDisturbance
from airship_sitl.environment.protocols import BodyDisturbance, WindField
from airship_sitl.environment.shear import CalmAir
from airship_sitl.physics import dynamics as dyn
from airship_sitl.physics.gnc import Rquat, euler2q
from airship_sitl.physics.params import AirshipModel, load_airship_model
from airship_sitl.vehicle_api import ActuatorState, AirshipLimits, VehicleState


def _frozen(cls, **fields):
    """An instance of the frozen dataclass `cls` (no __post_init__) with `fields`, without its
    __init__'s object.__setattr__ per field (a third of the Python cost of a physics step)."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


_ZERO3 = np.zeros(3)
_ZERO6 = np.zeros(6)
_ZERO3.setflags(write=False)
_ZERO6.setflags(write=False)


class Airship:
    """Implements airship_sitl.vehicle_api.SimulatedAirship."""

    def __init__(self, model: AirshipModel, *, p0_ned_m: Sequence[float] = (0.0, 0.0, -10.0),
                 yaw0_rad: float = 0.0, dt_s: float = 0.02, wind: Optional[WindField] = None,
                 disturbance: Optional[BodyDisturbance] = None, t0_s: float = 0.0) -> None:
        if not (0.0 < dt_s <= 0.1):
            raise ValueError(f"physics step dt_s must be in (0, 0.1] s, got {dt_s}")
        self.model = model
        self.dt_s = float(dt_s)
        self.wind = wind
        self.disturbance = disturbance
        # CalmAir and NoDisturbance are zeros: skip their per-step Python calls (exact types only)
        self._calm = wind is None or type(wind) is CalmAir
        self._no_disturbance = disturbance is None or type(disturbance) is NoDisturbance
        self.controller = LowLevelController(model)
        # its compiled twin's vectors (control/lowlevel.py compiled_update): one call per step
        self._gains = ll.gain_vector(self.controller)
        self._loop = np.zeros(ll.NSTATE)
        self._W = np.zeros(ll.NWIND)   # the low-level control's wind estimate (control/lowlevel.py)
        self._ref = np.zeros(ll.NREF)
        self._u_cmd = np.zeros(4)
        lim = model.cfg.control.limits
        self.limits = AirshipLimits(
            u_max_mps=lim.u_max_mps, u_min_mps=lim.u_min_mps, climb_max_mps=lim.climb_max_mps,
            yaw_rate_max_radps=math.radians(lim.yaw_rate_max_deg_s),
            T_side_max_n=model.cfg.thrusters.side.T_max_n,
            T_stern_max_n=model.cfg.thrusters.stern.T_max_n, accept_radius_m=lim.accept_radius_m)
        self._args = (model.P, model.M_RB, model.M_A, model.Minv, model.D_L, model.strip_x_m,
                      model.strip_Ddx_m2)
        self.t_s = float(t0_s)
        self.x = np.zeros(dyn.NX)
        self._saturated = False
        self._obs_args = (model.P, model.M_RB, model.M_A, model.D_L, model.strip_x_m, model.strip_Ddx_m2)
        self.reset(np.asarray(p0_ned_m, dtype=float), yaw0_rad)

    @classmethod
    def warm_up(cls, model: AirshipModel, dt_s: float = 0.02) -> None:
        """Compile every kernel a flight can call: a scratch airship stepped once under each
        reference type, and the windy path's kernels run on copies of its arrays. Call before a
        process says it is ready, so JIT compilation never stalls a link loop (a stall over
        0.5 s times MAVSDK out)."""
        scratch = cls(model, p0_ned_m=(0.0, 0.0, -10.0), dt_s=dt_s)
        for ref in (Idle(), PositionTarget((20.0, 0.0, -10.0), None, None),
                    VelocityTarget((1.0, 0.0, 0.1), 0.0, 0.0),
                    HeadingSpeedAltitude(0.1, 1.0, 10.0, 0.01, 0.0, 0.1),
                    CourseSpeedAltitude(0.1, 1.0, 10.0, 0.01),
                    PositionTarget((0.0, 0.0, 0.0), None, 0.5)):
            for _ in range(3):
                scratch.step(ref)
            scratch.step_n(ref, 2)
        # The scratch airship flies in calm air; the windy kernels (wind and disturbance arrays
        # writable there) on copies, so no wind object is ever stepped.
        for vw, tau in ((np.zeros(3), np.zeros(6)), (np.zeros(3), scratch._tau_disturbance())):
            ll.closed_loop_rk4(scratch.x.copy(), scratch._ref.copy(), scratch._loop.copy(),
                               scratch._gains, scratch._obs, vw, tau, scratch.dt_s, np.zeros(4),
                               scratch._W.copy(), *scratch._args)
            dyn.observe(scratch.x, vw, scratch._obs[dyn.O_V:dyn.O_V + 3], scratch.dt_s,
                        *scratch._obs_args)

    @property
    def batchable(self) -> bool:
        """Calm air and no body disturbance: `step_n` can take several steps in one call."""
        return self._calm and self._no_disturbance

    def step_n(self, reference: Reference, n: int
               ) -> tuple[VehicleState, list[float], list[tuple[float, float, float]]]:
        """`n` calls of `step(reference)` in one compiled call (calm air, no disturbance only:
        `batchable`); the same trajectory. Returns the state after the last step,
        |T_port| + |T_stbd| + |T_stern| (N) and p_ned (m) after each step (what a per-step
        caller would have read off each state)."""
        if not self.batchable:
            raise RuntimeError("step_n needs calm air and no body disturbance")
        ll.encode_reference(reference, self._ref)
        self.x, o, self._saturated, thrust, p_ned = ll.closed_loop_steps_calm(
            n, self.x, self._ref, self._loop, self._gains, self._obs, _ZERO6, self.dt_s,
            self._u_cmd, self._W, *self._args)
        for _ in range(n):
            self.t_s += self.dt_s
        self._publish(o)
        return self._state, thrust.tolist(), [tuple(p) for p in p_ned.tolist()]

    @classmethod
    def from_model_file(cls, path: str | Path, **kwargs) -> "Airship":
        """Build from a model file in configs/airships/ (see Airship.__init__ for kwargs)."""
        return cls(load_airship_model(path), **kwargs)

    def reset(self, p_ned_m: np.ndarray, yaw_rad: float) -> None:
        """At rest at p_ned_m (m), heading yaw_rad, level, actuators off."""
        self.x[:] = 0.0
        self.x[dyn.IX_P:dyn.IX_P + 3] = p_ned_m
        self.x[dyn.IX_Q:dyn.IX_Q + 4] = euler2q(0.0, 0.0, float(yaw_rad))
        self.controller.reset()
        ll.reset_loop_state(self._loop)
        self._W[:] = 0.0
        self._wind_now = self._wind_at(self.x[0:3], self.t_s)
        self._observe(_ZERO3, 0.0)

    def _wind_at(self, p: np.ndarray, t: float) -> np.ndarray:
        if self._calm:
            return _ZERO3
        return np.asarray(self.wind.wind_ned(p, t), dtype=float)

    def _observe(self, v_ned_prev: np.ndarray, dt: float) -> None:
        self._publish(dyn.observe(self.x, self._wind_now, v_ned_prev, dt, *self._obs_args))

    def _publish(self, o: np.ndarray) -> None:
        """Make observation vector `o` of the current x the published (read-only) state."""
        o.setflags(write=False)
        self._obs = o
        act = self.x[dyn.IX_ACT:dyn.IX_ACT + 4].tolist()
        self._state = _frozen(
            VehicleState,
            t_s=self.t_s, p_ned_m=o[dyn.O_P:dyn.O_P + 3], v_ned_mps=o[dyn.O_V:dyn.O_V + 3],
            a_ned_mps2=o[dyn.O_A:dyn.O_A + 3], q_ned_body=o[dyn.O_Q:dyn.O_Q + 4],
            rpy_rad=o[dyn.O_RPY:dyn.O_RPY + 3], v_body_mps=o[dyn.O_VB:dyn.O_VB + 3],
            omega_body_radps=o[dyn.O_W:dyn.O_W + 3], wind_ned_mps=o[dyn.O_WIND:dyn.O_WIND + 3],
            airspeed_mps=float(o[dyn.O_AIRSPEED]),
            actuators=_frozen(ActuatorState, T_port_n=act[0], T_stbd_n=act[1], mu_rad=act[2],
                              T_stern_n=act[3], saturated=self._saturated))

    @property
    def state(self) -> VehicleState:
        return self._state

    @property
    def wind_estimate_ne_mps(self) -> Optional[tuple[float, float]]:
        """The low-level control's wind estimate (m/s, north/east; control/wind_observer.py),
        None before its first step."""
        return wind_observer.estimate(self._W)

    def measure(self) -> Measured:
        """Take the readable LowLevelController's inputs for the coming step: the measured state,
        after one step of the wind observer, and tau_passive evaluated with its estimate (as the
        compiled loop does: a call advances the observer, so call it once per step)."""
        tp = ll.observe_and_passive(self.x, self._obs, self._W, self.dt_s, *self._obs_args)
        w_n, w_e = float(self._W[wind_observer.W_N]), float(self._W[wind_observer.W_E])
        o = self._obs.tolist()
        return Measured(
            psi_rad=o[dyn.O_RPY + 2], theta_rad=o[dyn.O_RPY + 1], phi_rad=o[dyn.O_RPY],
            r_radps=o[dyn.O_W + 2], u_mps=o[dyn.O_VB], u_r_mps=o[dyn.O_VREL],
            w_r_mps=o[dyn.O_VREL + 2], h_up_m=-o[dyn.O_P + 2], h_dot_mps=-o[dyn.O_V + 2],
            p_n_m=o[dyn.O_P], p_e_m=o[dyn.O_P + 1], v_n_mps=o[dyn.O_V], v_e_mps=o[dyn.O_V + 1],
            mu_rad=float(self.x[dyn.IX_ACT + 2]), tau_passive=tuple(tp.tolist()),
            w_n_mps=w_n, w_e_mps=w_e)

    def step(self, reference: Reference = Idle()) -> VehicleState:
        """Advance one dt_s under `reference` (closed loop): the low-level controller's update
        (LowLevelController, compiled as control.lowlevel.compiled_update) and the RK4 step in
        one compiled call."""
        ll.encode_reference(reference, self._ref)
        tau_d = self._tau_disturbance()
        if self._calm:  # calm air: the observation in the same compiled call
            self.x, o, self._saturated = ll.closed_loop_step_calm(
                self.x, self._ref, self._loop, self._gains, self._obs, tau_d, self.dt_s, self._u_cmd,
                self._W, *self._args)
            self.t_s += self.dt_s
            self._publish(o)
            return self._state
        v_before = self._obs[dyn.O_V:dyn.O_V + 3]
        self.x, self._saturated = ll.closed_loop_rk4(
            self.x, self._ref, self._loop, self._gains, self._obs, self._wind_now, tau_d, self.dt_s,
            self._u_cmd, self._W, *self._args)
        return self._advance(v_before)

    def step_open_loop(self, u_cmd: np.ndarray) -> VehicleState:
        """Advance one dt_s holding raw thruster commands [T_port N, T_stbd N, mu rad, T_stern N]."""
        tau_d = self._tau_disturbance()
        v_before = self._obs[dyn.O_V:dyn.O_V + 3]
        self.x = dyn.rk4_step(self.x, u_cmd, self._wind_now, tau_d, self.dt_s, *self._args)
        return self._advance(v_before)

    def _tau_disturbance(self) -> np.ndarray:
        if self._no_disturbance:
            return _ZERO6
        o = self._obs
        R = Rquat(self.x[dyn.IX_Q:dyn.IX_Q + 4])
        return np.asarray(self.disturbance.tau_body(self.t_s, R, o[dyn.O_VREL:dyn.O_VREL + 3],
                                                    o[dyn.O_P:dyn.O_P + 3]), dtype=float)

    def _advance(self, v_before: np.ndarray) -> VehicleState:
        self.t_s += self.dt_s
        self._wind_now = self._wind_at(self.x[0:3], self.t_s)
        self._observe(v_before, self.dt_s)
        return self._state
