"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and SET_ATTITUDE_TARGET -> a
`Reference` for the low-level control, with range checks and stream-freshness bookkeeping.

Which `type_mask` combinations mean what (bit set = field ignored; an airship cannot sway or
hover sideways on purpose, so accelerations and forces are refused):

| fields used                         | reference                                              |
|-------------------------------------|--------------------------------------------------------|
| x, y, z (velocity optional, ignored) | PositionTarget(p, yaw)                                 |
| vx, vy, vz                          | VelocityTarget(v, yaw, yaw_rate)                       |
| vx, vy and z (x, y, vz ignored)     | HeadingSpeedAltitude(psi = yaw or atan2(vy, vx), u = |v_xy|, h = -z, r_ff = yaw_rate) |
| vx, vy, vz and z (x, y ignored)     | as above with h_dot_ff = -vz                           |
| yaw and/or yaw_rate only            | hold the current position, PositionTarget(p_now, yaw)  |

Frames: LOCAL_NED (1), LOCAL_OFFSET_NED (7: position relative to the current position),
BODY_NED (8), BODY_OFFSET_NED (9), BODY_FRD (12) (x/y of position and velocity rotated by the
current yaw; body-offset positions relative to the current position). GLOBAL_INT variants: frames
0/5 (AMSL) and 3/6 (relative to home).

SET_ATTITUDE_TARGET: roll and pitch are not commandable on an airship and are ignored; the yaw of
the quaternion (or the body yaw rate, when the attitude is masked) sets the heading, `thrust`
in [0, 1] sets the forward speed as a fraction of the vehicle's u_max, the altitude is held at the
value it had when attitude control began.

Range checks (a setpoint failing any is refused with a STATUSTEXT and counted, the previous
setpoint stays in force): every used field finite; |v_xy| <= u_max, |vz| <= climb_max,
|yaw_rate| <= yaw_rate_max (up to 5 % beyond a limit is clamped to it), u >= u_min; positions within ASH_MAX_DIST of home and altitude within
[-100, ASH_MAX_ALT] m above home; thrust in [0, 1]; quaternion of unit norm (+-1%).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_sitl.control.references import HeadingSpeedAltitude, PositionTarget, Reference, VelocityTarget
from airship_sitl.vehicle_api import AirshipLimits

POS = 0b111
VEL = 0b111 << 3
ACC = 0b111 << 6
FORCE = 1 << 9
YAW = 1 << 10
YAW_RATE = 1 << 11

LOCAL_FRAMES = {
    mav.MAV_FRAME_LOCAL_NED,
    mav.MAV_FRAME_LOCAL_OFFSET_NED,
    mav.MAV_FRAME_BODY_NED,
    mav.MAV_FRAME_BODY_OFFSET_NED,
    mav.MAV_FRAME_BODY_FRD,
}
GLOBAL_FRAMES = {
    mav.MAV_FRAME_GLOBAL: False,
    mav.MAV_FRAME_GLOBAL_INT: False,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: True,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True,
}


class SetpointRejected(ValueError):
    """A setpoint that cannot be flown; the message says why."""


@dataclass(frozen=True)
class Bounds:
    """What a setpoint is checked against (SI)."""

    limits: AirshipLimits
    home_ned: tuple[float, float, float]
    max_dist_m: float
    max_alt_m: float


@dataclass(frozen=True)
class VehicleNow:
    """The vehicle state a relative setpoint refers to."""

    p_ned: tuple[float, float, float]
    yaw_rad: float


def _finite(name: str, *vals: float) -> None:
    for v in vals:
        if not math.isfinite(v):
            raise SetpointRejected(f"{name} not finite ({v})")


def check_position(p: tuple[float, float, float], b: Bounds) -> None:
    """Refuse positions outside the operating area."""
    _finite("position", *p)
    d = math.hypot(p[0] - b.home_ned[0], p[1] - b.home_ned[1])
    if d > b.max_dist_m:
        raise SetpointRejected(f"position {d:.0f} m from home > {b.max_dist_m:.0f}")
    h = b.home_ned[2] - p[2]
    if not -100.0 <= h <= b.max_alt_m:
        raise SetpointRejected(f"altitude {h:.1f} m above home outside [-100, {b.max_alt_m:g}]")


TOLERANCE = 1.05
"""Up to 5 % beyond a vehicle limit is clamped to the limit (rounding in a client's own limit
handling); more is refused."""


def _clamp_vel(v: tuple[float, float, float], b: Bounds, use_vz: bool = True) -> tuple[float, float, float]:
    _finite("velocity", *v)
    vx, vy, vz = v
    sp = math.hypot(vx, vy)
    u_max = b.limits.u_max_mps
    if sp > TOLERANCE * u_max + 1e-6:
        raise SetpointRejected(f"speed {sp:.2f} m/s > u_max {u_max:.2f}")
    if sp > u_max:
        vx, vy = vx * u_max / sp, vy * u_max / sp
    c = b.limits.climb_max_mps
    if use_vz:
        if abs(vz) > TOLERANCE * c + 1e-6:
            raise SetpointRejected(f"vz {vz:.2f} m/s beyond climb_max {c:.2f}")
        vz = max(-c, min(c, vz))
    return (vx, vy, vz)


def _clamp_yaw_rate(r: float, b: Bounds) -> float:
    _finite("yaw_rate", r)
    rm = b.limits.yaw_rate_max_radps
    if abs(r) > TOLERANCE * rm + 1e-6:
        raise SetpointRejected(f"yaw rate {r:.3f} rad/s beyond {rm:.3f}")
    return max(-rm, min(rm, r))


def _rot(yaw: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x - s * y, s * x + c * y


def reference_from_target(
    type_mask: int,
    p: Optional[tuple[float, float, float]],
    v: tuple[float, float, float],
    yaw: float,
    yaw_rate: float,
    now: VehicleNow,
    b: Bounds,
) -> Reference:
    """Reference for a position target whose position (already NED, absolute) is `p`."""
    if not type_mask & FORCE and (type_mask & ACC) != ACC:
        raise SetpointRejected("acceleration setpoints are not supported by an airship")
    if type_mask & FORCE:
        raise SetpointRejected("force setpoints are not supported by an airship")
    use_yaw = not type_mask & YAW
    use_rate = not type_mask & YAW_RATE
    if use_yaw:
        _finite("yaw", yaw)
    if use_rate:
        yaw_rate = _clamp_yaw_rate(yaw_rate, b)
    pos_bits = type_mask & POS
    vel_bits = (type_mask & VEL) >> 3
    yaw_ref = yaw if use_yaw else None
    rate_ref = yaw_rate if use_rate else None
    if pos_bits == 0:  # full position (velocity, if given, is only feed-forward)
        assert p is not None
        check_position(p, b)
        return PositionTarget((p[0], p[1], p[2]), yaw_ref, None)
    if pos_bits == POS and vel_bits == 0:
        v = _clamp_vel(v, b)
        return VelocityTarget((v[0], v[1], v[2]), yaw_ref, yaw_rate if use_rate else None)
    if pos_bits == 0b011 and vel_bits in (0b000, 0b100):  # vx, vy (+vz) and z
        assert p is not None
        _finite("z", p[2])
        use_vz = vel_bits == 0
        v = _clamp_vel(v, b, use_vz)
        check_position((now.p_ned[0], now.p_ned[1], p[2]), b)
        u = math.hypot(v[0], v[1])
        if u < b.limits.u_min_mps - 1e-6:
            raise SetpointRejected(f"speed {u:.2f} < u_min {b.limits.u_min_mps:.2f}")
        psi = yaw if use_yaw else (math.atan2(v[1], v[0]) if u > 1e-6 else now.yaw_rad)
        return HeadingSpeedAltitude(
            psi_rad=psi, u_mps=u, h_up_m=-p[2], r_ff_radps=yaw_rate if use_rate else 0.0,
            h_dot_ff_mps=-v[2] if use_vz else 0.0,
        )
    if pos_bits == POS and vel_bits == 0b111 and (use_yaw or use_rate):
        return PositionTarget(now.p_ned, yaw_ref if use_yaw else now.yaw_rad, None)
    raise SetpointRejected(f"type_mask 0x{type_mask:04x} is not a supported combination")


def parse_local_ned(m, now: VehicleNow, b: Bounds) -> tuple[Reference, Optional[tuple], Optional[tuple]]:
    """SET_POSITION_TARGET_LOCAL_NED -> (reference, target p_ned or None, target v_ned or None)."""
    if m.coordinate_frame not in LOCAL_FRAMES:
        raise SetpointRejected(f"frame {m.coordinate_frame} unsupported for local setpoints")
    mask = m.type_mask
    x, y, z = m.x, m.y, m.z
    vx, vy, vz = m.vx, m.vy, m.vz
    body = m.coordinate_frame in (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED, mav.MAV_FRAME_BODY_FRD)
    if body:
        if not mask & 0b011:
            x, y = _rot(now.yaw_rad, x, y)
        if not mask & 0b011000:
            vx, vy = _rot(now.yaw_rad, vx, vy)
    p = None
    if (mask & POS) != POS:
        if m.coordinate_frame in (mav.MAV_FRAME_LOCAL_OFFSET_NED, mav.MAV_FRAME_BODY_OFFSET_NED, mav.MAV_FRAME_BODY_FRD):
            p = (now.p_ned[0] + x, now.p_ned[1] + y, now.p_ned[2] + z)
        else:
            p = (x, y, z)
    ref = reference_from_target(mask, p, (vx, vy, vz), m.yaw, m.yaw_rate, now, b)
    return ref, p if (mask & POS) == 0 else None, (vx, vy, vz) if (mask & VEL) != VEL else None


def parse_global_int(m, now: VehicleNow, b: Bounds, to_ned, home_alt_amsl_m: float):
    """SET_POSITION_TARGET_GLOBAL_INT -> (reference, target p_ned or None, target v_ned or None).
    `to_ned(lat_deg, lon_deg, alt_amsl_m)` converts to the local frame."""
    if m.coordinate_frame not in GLOBAL_FRAMES:
        raise SetpointRejected(f"frame {m.coordinate_frame} unsupported for global setpoints")
    mask = m.type_mask
    p = None
    if (mask & POS) != POS:
        _finite("alt", m.alt)
        lat, lon = m.lat_int / 1e7, m.lon_int / 1e7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise SetpointRejected(f"lat/lon {lat:.7f}/{lon:.7f} out of range")
        alt = m.alt + home_alt_amsl_m if GLOBAL_FRAMES[m.coordinate_frame] else m.alt
        n, e, d = to_ned(lat, lon, alt)
        p = (n, e, d)
    ref = reference_from_target(mask, p, (m.vx, m.vy, m.vz), m.yaw, m.yaw_rate, now, b)
    return ref, p if (mask & POS) == 0 else None, (m.vx, m.vy, m.vz) if (mask & VEL) != VEL else None


def parse_attitude(m, now: VehicleNow, b: Bounds, hold_h_up_m: float) -> Reference:
    """SET_ATTITUDE_TARGET -> HeadingSpeedAltitude (see module docstring)."""
    mask = m.type_mask
    use_att = not mask & 0x80
    use_yaw_rate = not mask & 0x04
    use_thrust = not mask & 0x40
    r_ff = 0.0
    if use_att:
        q = [float(v) for v in m.q]
        _finite("q", *q)
        nq = math.sqrt(sum(v * v for v in q))
        if abs(nq - 1.0) > 0.01:
            raise SetpointRejected(f"quaternion norm {nq:.3f} != 1")
        w, x, y, z = (v / nq for v in q)
        psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    elif use_yaw_rate:
        r_ff = _clamp_yaw_rate(m.body_yaw_rate, b)
        psi = now.yaw_rad + 0.5 * r_ff  # lead the heading by half a second of the commanded rate
    else:
        psi = now.yaw_rad
    u = 0.0
    if use_thrust:
        _finite("thrust", m.thrust)
        if not 0.0 <= m.thrust <= 1.0:
            raise SetpointRejected(f"thrust {m.thrust:g} outside [0, 1]")
        u = m.thrust * b.limits.u_max_mps
    return HeadingSpeedAltitude(psi_rad=psi, u_mps=u, h_up_m=hold_h_up_m, r_ff_radps=r_ff)
