"""Pieces shared by the vehicle, the formation module and the ground station.

Only leaf utilities live here (the sim clock, geodesy, configuration errors, the project's MAVLink
constants), so that `airship_sitl`, `autopilot` and `ground_station` never import each other.
"""
