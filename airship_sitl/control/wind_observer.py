"""The low-level control's wind estimate: a model-based disturbance observer.

The controller's feed-forward cancels the hull's passive loads tau_passive (control/lowlevel.py),
which depend on the body velocity relative to the air: the Munk moment of a few tenths of m/s of
sideslip is of the size of the yaw authority. The air-relative velocity is not measured: the
airship has an INS (body velocity over ground nu, attitude, rates), a 1-D pitot (the body-x
airspeed u_r) and knows its thrusters' state. As in model-based wind estimation for robotic
airships (Marton, Fioravanti, Azinheira, de Paiva 2019: GPS, IMU and a 1-D pitot with the
airship's model), the observer looks for the wind w (3-D) that makes the model agree with
the measured motion (docs/control.md, "Wind"):

    r(w) = M nu_dot - tau_thr(act) - tau_passive(x; w)      (surge, sway, heave, yaw rows)
    p(w) = (nu_x - (R^T w)_x) - u_r                          (the pitot)

nu_dot is the INS body acceleration (the difference of nu over the step). Each step takes a
Gauss-Newton step on the weighted squares of r and p (Jacobian by finite differences, a small
Levenberg term for the directions the motion does not show), relaxed over TAU_S: the estimate
follows the mean wind and the slow part of the gusts, the fast part is left to the feedback.

State vector W (NW floats): w_n, w_e, w_d (m/s), initialised flag, nu of the previous step (6).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from airship_sitl.physics import dynamics as _dyn

NW = 10
W_N, W_E, W_D, W_HAS, W_NU = 0, 1, 2, 3, 4

TAU_S = 0.5
"""Relaxation time (s) of the estimate toward the Gauss-Newton solution. The simulated sensors
are noise-free (the INS is the simulator's state), so a fast observer costs nothing here; with
a real IMU's noise it would be slower."""
FORCE_SCALE_N = 1.0
"""Residual of the surge, sway and heave rows (N) that counts as much as ..."""
MOMENT_SCALE_NM = 5.0
"""... this residual of the yaw row (N m) and ..."""
PITOT_SCALE_MPS = 0.02
"""... this pitot residual (m/s)."""
DAMPING = 1e-2
"""Levenberg term (in units of the normal matrix of a 1 N / (m/s) row)."""
PROBE_MPS = 0.05
"""Finite-difference step (m/s) of the Jacobian."""
ROWS = (0, 1, 2, 5)
"""The rows of the model's equations of motion compared: surge, sway, heave, yaw."""

_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def _residual(x: np.ndarray, nu_dot: np.ndarray, tau_thr: np.ndarray, M: np.ndarray,
              w: np.ndarray, P: np.ndarray, MRB: np.ndarray, MA: np.ndarray,
              DL: np.ndarray, strip_x: np.ndarray, strip_Ddx: np.ndarray) -> np.ndarray:
    tp = _dyn.tau_passive(x, w, P, MRB, MA, DL, strip_x, strip_Ddx)
    out = np.empty(4)
    for k in range(4):
        i = ROWS[k]
        s = 0.0
        for j in range(6):
            s += M[i, j] * nu_dot[j]
        scale = MOMENT_SCALE_NM if i == 5 else FORCE_SCALE_N
        out[k] = (s - tau_thr[i] - tp[i]) / scale
    return out


@njit(**_JIT)
def observe(W: np.ndarray, x: np.ndarray, u_r_mps: float, dt: float, P: np.ndarray,
            MRB: np.ndarray, MA: np.ndarray, DL: np.ndarray, strip_x: np.ndarray,
            strip_Ddx: np.ndarray) -> None:
    """One step of the observer (module docstring) on W, updated in place: x the state now (its
    nu, attitude and actuator states are what the INS and the thrusters report), u_r_mps the
    pitot's reading, dt (s) since the previous call."""
    nu = x[_dyn.IX_NU:_dyn.IX_NU + 6]
    R = _dyn.Rquat(x[_dyn.IX_Q:_dyn.IX_Q + 4])
    ex = np.empty(3)                       # body x axis in NED
    for i in range(3):
        ex[i] = R[i, 0]
    if W[W_HAS] == 0.0:
        # First look: the pitot gives the wind along the hull, the rest is taken as zero.
        z = nu[0] - u_r_mps
        for i in range(3):
            W[W_N + i] = z * ex[i]
        for j in range(6):
            W[W_NU + j] = nu[j]
        W[W_HAS] = 1.0
        return
    nu_dot = np.empty(6)
    for j in range(6):
        nu_dot[j] = (nu[j] - W[W_NU + j]) / dt
        W[W_NU + j] = nu[j]
    M = MRB + MA
    tau_thr = _dyn.tau_thrusters(x[_dyn.IX_ACT:_dyn.IX_ACT + 4], P)
    w = np.empty(3)
    for i in range(3):
        w[i] = W[W_N + i]
    r0 = _residual(x, nu_dot, tau_thr, M, w, P, MRB, MA, DL, strip_x, strip_Ddx)
    J = np.empty((5, 3))
    r = np.empty(5)
    for k in range(4):
        r[k] = r0[k]
    for c in range(3):
        wp = w.copy()
        wp[c] += PROBE_MPS
        rc = _residual(x, nu_dot, tau_thr, M, wp, P, MRB, MA, DL, strip_x, strip_Ddx)
        for k in range(4):
            J[k, c] = (rc[k] - r0[k]) / PROBE_MPS
    # pitot row: p = nu_x - ex . w - u_r, dp/dw = -ex
    r[4] = (nu[0] - ex[0] * w[0] - ex[1] * w[1] - ex[2] * w[2] - u_r_mps) / PITOT_SCALE_MPS
    for c in range(3):
        J[4, c] = -ex[c] / PITOT_SCALE_MPS
    A = J.T @ J
    for c in range(3):
        A[c, c] += DAMPING
    b = J.T @ r
    d = np.linalg.solve(A, b)
    g = min(1.0, dt / TAU_S)
    if math.isfinite(d[0]) and math.isfinite(d[1]) and math.isfinite(d[2]):
        for i in range(3):
            W[W_N + i] = w[i] - g * d[i]


def estimate(W: np.ndarray) -> tuple[float, float] | None:
    """(w_n, w_e) (m/s) of W, None before its first step."""
    return (float(W[W_N]), float(W[W_E])) if W[W_HAS] else None
