"""Low-level control: references (heading, speed, altitude, velocity, position) to thruster commands."""
