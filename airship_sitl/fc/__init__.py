"""The simulated flight controller: MAVLink protocol logic over a `SimulatedAirship`.

Every module here is free of sockets and of the wall clock: `core.FlightController` receives
decoded pymavlink messages with the name of the link they came in on, and queues outgoing
messages per link. `runner.py` and `airship_sitl.links` put it on UDP.
"""
