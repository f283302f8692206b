"""Altitude dynamics d h / dt (h positive up, m; rates in m/s).

The paper's behavioural variables are psi, v_x,b and z; pitch is not one (Sec. 3). Here the
altitude is h = -z_ned so that "dh > 0 = above the leader" reads the same in the code and in the
formation matrix.
"""

from __future__ import annotations


def lead_altitude_rate(h_up_m: float, h_form_up_m: float, lambda_z: float) -> float:
    """Lead altitude attractor (note 2.5, [R]: from "the fourth column is the desired altitude for
    the formation"): dh/dt = -lambda_z (h - h_form). Attractor at h_form, slope -lambda_z."""
    return -lambda_z * (h_up_m - h_form_up_m)


def follower_altitude_attractor(h_leader_up_m: float, dh_m: float) -> float:
    """Where the follower's altitude attractor sits (m, up): h_leader + dh, dh > 0 = above the
    leader (eq. 16 corrected, note 3.2)."""
    return h_leader_up_m + dh_m


def follower_altitude_rate(
    h_up_m: float, h_leader_up_m: float, dh_m: float, lambda_z: float
) -> float:
    """Follower altitude attractor (eq. 16 corrected; note 3.2 and 4 items 1-2), m/s:
    dh_i/dt = -lambda_z (h_i - (h_j + dh)). The printed -lambda_z (z_i - z_leader + dh) puts the
    attractor at z_leader - dh, contradicting the text's z_leader + dh; with h up and dh a height
    the attractor is at h_j + dh. h_j is the leader's measured altitude (the text's "target's
    altitude" is a leftover from the lead's attractor)."""
    return -lambda_z * (h_up_m - follower_altitude_attractor(h_leader_up_m, dh_m))
