"""Attractor dynamics of Bicho et al., "Airship Formation Control", as pure functions.

One module per equation group: heading (yaw psi), speed (path speed v = v_x,b), altitude (h, up)
and the time-scale rules that make the superposition work. Angles are radians in the local NED
frame, clockwise from north (psi = atan2(east, north)); every angle difference is wrapped to
(-pi, pi]. Equation numbers refer to the seed paper; the corrections to its printed equations
("note N" in the docstrings) are listed with their reasons in docs/attractor_dynamics.md,
section 3.
"""

from autopilot.dynamics import altitude, heading, speed, timescales

__all__ = ["altitude", "heading", "speed", "timescales"]
