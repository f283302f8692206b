"""The two contracts between the environment and the 6-DOF physics.

The physics evaluates both once per physics step per airship and holds the result over the RK4
stages (airship_model.md section 0, item 7).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class WindField(Protocol):
    """Air velocity as a function of position and sim time, shared by the whole swarm.

    Every airship process builds the same field from the scenario's seed and configuration, so
    the field is a pure function of (p, t): no state, no dependence on call order.
    """

    def wind_ned(self, p_ned_m: np.ndarray, t_s: float) -> np.ndarray:
        """(3,) velocity OF the air at p_ned_m (local NED, m) and sim time t_s (s), NED, m/s.

        A wind blowing "from" north moves the air toward the south: negative north component.
        """
        ...


@runtime_checkable
class BodyDisturbance(Protocol):
    """A generalized force added to the thrusters' tau (airship_model.md eq. tau_dist, section 2.2)."""

    def tau_body(
        self,
        t_s: float,
        R_ned_body: np.ndarray,
        v_body_rel_mps: np.ndarray,
        p_ned_m: np.ndarray | None = None,
    ) -> np.ndarray:
        """(6,) body-frame disturbance [X, Y, Z, K, M, N] in N and N m at sim time t_s (s).

        R_ned_body (3, 3) rotates body FRD vectors into NED; v_body_rel_mps (3,) is the body's
        velocity relative to the air the physics sees, in body FRD, m/s; p_ned_m (3,) the body
        origin's position (local NED, m). Disturbances that depend on height (the paper mode's
        eq. 14 wind) require p_ned_m and raise ValueError without it.
        """
        ...
