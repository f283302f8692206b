"""The typed boundary between the simulated airship (physics + environment + low-level control)
and the flight controller that speaks MAVLink about it.

The flight controller holds a `SimulatedAirship`, calls `step(reference)` once per physics step
(`dt_s`, driven by the injected clock), and reports `state` as telemetry. Nothing here knows MAVLink.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol

import numpy as np

from airship_sitl.control.references import Reference


@dataclass(frozen=True)
class ActuatorState:
    """Thruster state after the first-order lags and limits."""

    T_port_n: float      # port vectored thruster, N (>= 0)
    T_stbd_n: float      # starboard vectored thruster, N (>= 0)
    mu_rad: float        # common vectoring angle, rad (0 forward, +pi/2 thrust up)
    T_stern_n: float     # stern lateral thruster, N (+ = force to starboard)
    saturated: bool      # any channel clipped at its limit during the last step


@dataclass(frozen=True)
class VehicleState:
    """Truth state of one airship at sim time t_s. Arrays are read-only copies."""

    t_s: float                    # sim time, s
    p_ned_m: np.ndarray           # (3,) position of the body origin (centre of buoyancy), local NED, m
    v_ned_mps: np.ndarray         # (3,) ground velocity, NED, m/s
    a_ned_mps2: np.ndarray        # (3,) ground acceleration, NED, m/s^2 (for an IMU / HIGHRES_IMU)
    q_ned_body: np.ndarray        # (4,) unit quaternion [w, x, y, z], rotates body FRD into NED
    rpy_rad: np.ndarray           # (3,) roll phi, pitch theta, yaw psi (Z-Y-X Euler), rad
    v_body_mps: np.ndarray        # (3,) ground velocity in body FRD (u, v, w), m/s
    omega_body_radps: np.ndarray  # (3,) body rates (p, q, r), rad/s
    wind_ned_mps: np.ndarray      # (3,) air velocity at the airship, NED, m/s
    airspeed_mps: float           # |air-relative velocity|, m/s
    actuators: ActuatorState

    @property
    def h_up_m(self) -> float:
        """Altitude above the scenario origin, m, positive up."""
        return float(-self.p_ned_m[2])

    @property
    def ground_speed_mps(self) -> float:
        """Horizontal ground speed, m/s."""
        return float(np.hypot(self.v_ned_mps[0], self.v_ned_mps[1]))


@dataclass(frozen=True)
class AirshipLimits:
    """What the vehicle can do, for the flight controller's range checks and parameters."""

    u_max_mps: float          # max forward airspeed the controller will command, m/s
    u_min_mps: float          # min forward speed (may be negative: reverse), m/s
    climb_max_mps: float      # max climb/descent rate commanded, m/s
    yaw_rate_max_radps: float # max yaw rate commanded, rad/s
    T_side_max_n: float       # per vectored thruster, N
    T_stern_max_n: float      # stern thruster, N
    accept_radius_m: float = 8.0  # radius within which the airship can hold station, m


class SimulatedAirship(Protocol):
    """One airship's physics, environment and low-level control, advanced in fixed steps."""

    dt_s: float               # physics step, s
    limits: AirshipLimits

    @property
    def state(self) -> VehicleState: ...

    @property
    def wind_estimate_ne_mps(self) -> Optional[tuple[float, float]]:
        """The onboard wind estimate (m/s, north/east), None before there is one; what the
        vehicle knows of the wind (the state's wind_ned_mps is the simulator's truth)."""
        ...

    def step(self, reference: Reference) -> VehicleState:
        """Advance one dt_s holding `reference`; return the new state."""
        ...

    def reset(self, p_ned_m: np.ndarray, yaw_rad: float) -> None:
        """Put the airship at rest at p_ned_m (m) with heading yaw_rad, actuators off."""
        ...
