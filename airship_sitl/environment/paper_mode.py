"""Body disturbances: none, or the paper's capped "turbulence + wind" force (Bicho et al. 2.3).

Paper mode (airship_model.md section 3.3, an interpretation [E] of the paper's text)::

    tau_dist = sat_{tau_max/4}( tau_noise + tau_wind )          per axis, N and N m

* tau_noise: white noise, std = noise_std_frac * tau_max / 4 per axis, one sample per hold
  period (held over the physics step and its RK4 stages), drawn from (scenario seed, airship id,
  sample index): a pure function of sim time, whatever the call order.
* tau_wind: the force of the eq. (14) wind on the hull, modelled as the change in per-axis
  quadratic drag that the wind causes,
      F_i = k_i ( |v_i| v_i - |v_i - w_i| (v_i - w_i) ),   i = x, y, z (body FRD),
  with v = v_body_rel_mps (the body velocity relative to the air the physics sees, calm air in
  paper mode) and w = R^T v_w^n the eq. (14) wind in body axes. A hull at rest gets k |w| w along
  the wind; a hull drifting with the wind gets exactly the drag that the physics applies, undone.
  The wind's moments are zero (the body origin is the centre of buoyancy).
* The cap: "both contributions were limited to a maximum of one quarter of the airship thrusters
  maximum torque" (paper 2.3), applied per axis to the sum.
"""

from __future__ import annotations

import math

import numpy as np

from airship_sitl.environment.shear import ShearWind

_SEED_TAG = 0x50415052  # "PAPR"
_BLOCK = 4096  # noise samples generated at a time


class NoDisturbance:
    """tau_dist = 0."""

    def tau_body(
        self,
        t_s: float,
        R_ned_body: np.ndarray,
        v_body_rel_mps: np.ndarray,
        p_ned_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """(6,) zeros, N and N m."""
        return np.zeros(6)


class PaperModeDisturbance:
    """The paper's capped white-noise + eq. (14) wind body disturbance (module docstring)."""

    def __init__(
        self,
        seed: int,
        airship_id: int,
        tau_max: np.ndarray,
        wind: ShearWind,
        *,
        noise_std_frac: tuple[float, ...] = (0.5, 0.5, 0.5, 0.0, 0.0, 0.0),
        noise_hold_s: float = 0.05,
        wind_drag_Ns2pm2: tuple[float, float, float] = (0.2, 10.0, 10.0),
    ) -> None:
        """seed: scenario seed (>= 0); airship_id: MAVLink system id (>= 0); tau_max (6,): the
        thrusters' per-axis reach (N, N m), the cap is tau_max/4; wind: the eq. (14) mean wind;
        noise_std_frac (6,): noise std per axis as a fraction of the cap; noise_hold_s: how long
        one noise sample is held (s); wind_drag_Ns2pm2 (3,): k_x, k_y, k_z of the wind force
        (N s^2/m^2)."""
        tau_max = np.asarray(tau_max, dtype=float)
        if tau_max.shape != (6,) or not np.all(np.isfinite(tau_max)) or np.any(tau_max < 0):
            raise ValueError(f"tau_max must be a finite (6,) array >= 0, got {tau_max!r}")
        std = np.asarray(noise_std_frac, dtype=float)
        k = np.asarray(wind_drag_Ns2pm2, dtype=float)
        if std.shape != (6,) or np.any(std < 0):
            raise ValueError(f"noise_std_frac must be 6 values >= 0, got {noise_std_frac!r}")
        if k.shape != (3,) or np.any(k < 0):
            raise ValueError(f"wind_drag_Ns2pm2 must be 3 values >= 0, got {wind_drag_Ns2pm2!r}")
        if not noise_hold_s > 0:
            raise ValueError(f"noise_hold_s must be > 0, got {noise_hold_s}")
        if seed < 0 or airship_id < 0:
            raise ValueError(f"seed and airship_id must be >= 0, got {seed}, {airship_id}")
        self.seed = int(seed)
        self.airship_id = int(airship_id)
        self.cap = 0.25 * tau_max
        self.noise_std = std * self.cap
        self.noise_hold_s = float(noise_hold_s)
        self.wind = wind
        self.k_wind = k
        self._k = k.tolist()
        self._cap = self.cap.tolist()
        self._ex, self._ey = float(wind.e_along_ned[0]), float(wind.e_along_ned[1])
        self._block_index = -1
        self._block = np.zeros((_BLOCK, 6))

    def noise(self, t_s: float) -> np.ndarray:
        """(6,) the white-noise part at sim time t_s (s), before the cap, N and N m."""
        if t_s < 0:
            raise ValueError(f"t_s must be >= 0, got {t_s}")
        # The small offset keeps t = n * hold in sample n despite rounding of t.
        n = math.floor(t_s / self.noise_hold_s + 1e-9)
        b, i = divmod(n, _BLOCK)
        if b != self._block_index:
            ss = np.random.SeedSequence([self.seed, _SEED_TAG, self.airship_id, b])
            self._block = np.random.default_rng(ss).standard_normal((_BLOCK, 6)) * self.noise_std
            self._block_index = b
        return self._block[i].copy()

    def wind_force(
        self, R_ned_body: np.ndarray, v_body_rel_mps: np.ndarray, p_ned_m: np.ndarray
    ) -> np.ndarray:
        """(6,) the eq. (14) wind's force on the hull before the cap (moments zero), N."""
        out = np.zeros(6)
        out[:3] = self._wind_force3(np.asarray(R_ned_body, dtype=float), v_body_rel_mps, p_ned_m)
        return out

    def _wind_force3(
        self, R: np.ndarray, v_body_rel_mps: np.ndarray, p_ned_m: np.ndarray
    ) -> list[float]:
        # Plain floats: numpy's per-call overhead on 3-vectors would dominate this.
        u = self.wind.speed_mps(self.wind.origin_agl_m - float(p_ned_m[2]))
        wn, we = u * self._ex, u * self._ey  # wind in NED, no vertical part
        r = R.ravel().tolist()
        v = (
            v_body_rel_mps.tolist()
            if isinstance(v_body_rel_mps, np.ndarray)
            else list(v_body_rel_mps)
        )
        f = []
        for i in range(3):
            wi = r[i] * wn + r[3 + i] * we  # (R^T w^n)_i
            vi = float(v[i])
            vri = vi - wi
            f.append(self._k[i] * (abs(vi) * vi - abs(vri) * vri))
        return f

    def tau_body(
        self,
        t_s: float,
        R_ned_body: np.ndarray,
        v_body_rel_mps: np.ndarray,
        p_ned_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """(6,) sat_{tau_max/4}(noise + wind force) in body FRD, N and N m.

        p_ned_m (3,), the airship's position (NED, m), is needed for the height of eq. (14).
        """
        if p_ned_m is None:
            raise ValueError(
                "PaperModeDisturbance.tau_body needs p_ned_m (the eq. 14 wind depends on height)"
            )
        n = self.noise(t_s).tolist()
        f = self._wind_force3(np.asarray(R_ned_body, dtype=float), v_body_rel_mps, p_ned_m)
        tau = [n[0] + f[0], n[1] + f[1], n[2] + f[2], n[3], n[4], n[5]]
        return np.array([min(max(x, -c), c) for x, c in zip(tau, self._cap)])
