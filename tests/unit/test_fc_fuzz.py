"""Random field values (NaN, inf, huge, negative) in every message the FC handles: no exception
escapes `handle`, every command gets exactly one COMMAND_ACK, and the vehicle keeps flying."""

from __future__ import annotations

import math
import os
import random
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from airship_common.clock import ManualClock
from airship_sitl.airship import Airship
from airship_sitl.fc.core import FcConfig, FlightController
from airship_sitl.fc.geo import GeoPoint

MODEL = Path(__file__).resolve().parents[2] / "configs" / "airships" / "as800.yaml"
FLOATS = [math.nan, math.inf, -math.inf, 0.0, -1.0, 1.0, 1e9, -1e9, 3.5, 1e-9, 21196.0, 4.0, 129.0]
INTS = [0, 1, -1, 2**31 - 1, -(2**31), 255, 65535, 7, 3]
COMMANDS = [400, 176, 22, 21, 20, 17, 192, 178, 300, 224, 179, 511, 510, 512, 520, 246, 31010, 12345]


def rf(rng):
    return rng.choice(FLOATS) if rng.random() < 0.6 else rng.uniform(-1e4, 1e4)


def ri(rng, lo, hi):
    return rng.choice([v for v in INTS if lo <= v <= hi] or [lo]) if rng.random() < 0.5 else rng.randint(lo, hi)


def random_message(rng):
    k = rng.randrange(9)
    if k == 0:
        return mav.MAVLink_command_long_message(3, 1, rng.choice(COMMANDS), 0, *[rf(rng) for _ in range(7)])
    if k == 1:
        return mav.MAVLink_command_int_message(3, 1, ri(rng, 0, 20), rng.choice(COMMANDS), 0, 0,
                                               *[rf(rng) for _ in range(4)], ri(rng, -(2**31), 2**31 - 1),
                                               ri(rng, -(2**31), 2**31 - 1), rf(rng))
    if k == 2:
        return mav.MAVLink_set_position_target_local_ned_message(
            0, 3, 1, ri(rng, 0, 21), ri(rng, 0, 65535), *[rf(rng) for _ in range(11)])
    if k == 3:
        return mav.MAVLink_set_position_target_global_int_message(
            0, 3, 1, ri(rng, 0, 21), ri(rng, 0, 65535), ri(rng, -(2**31), 2**31 - 1),
            ri(rng, -(2**31), 2**31 - 1), *[rf(rng) for _ in range(9)])
    if k == 4:
        return mav.MAVLink_set_attitude_target_message(0, 3, 1, ri(rng, 0, 255), [rf(rng) for _ in range(4)],
                                                       rf(rng), rf(rng), rf(rng), rf(rng))
    if k == 5:
        return mav.MAVLink_mission_count_message(3, 1, ri(rng, 0, 65535), ri(rng, 0, 255))
    if k == 6:
        return mav.MAVLink_mission_item_int_message(3, 1, ri(rng, 0, 65535), ri(rng, 0, 20), rng.choice(
            [16, 17, 18, 19, 20, 21, 22, 31, 178, 31010, 5001, 5100, 999]), 0, 1, *[rf(rng) for _ in range(4)],
            ri(rng, -(2**31), 2**31 - 1), ri(rng, -(2**31), 2**31 - 1), rf(rng), ri(rng, 0, 255))
    if k == 7:
        name = rng.choice([b"MIS_TAKEOFF_ALT", b"NAV_DLL_ACT", b"MAV_SYS_ID", b"", b"X" * 16, b"SR_POS_HZ"])
        return mav.MAVLink_param_set_message(3, 1, name, rf(rng), ri(rng, 1, 10))
    return mav.MAVLink_manual_control_message(3, ri(rng, -32768, 32767), ri(rng, -32768, 32767),
                                              ri(rng, -32768, 32767), ri(rng, -32768, 32767), ri(rng, 0, 65535))


def test_random_messages_never_crash_and_every_command_is_acked() -> None:
    rng = random.Random(1234)
    clock = ManualClock()
    fc = FlightController(Airship.from_model_file(MODEL, p0_ned_m=(0.0, 0.0, -10.0)), clock,
                          FcConfig(sysid=3, origin=GeoPoint(47.4, 8.5, 500.0)))
    client, parser = mav.MAVLink(None, 245, 190), mav.MAVLink(None, 0, 0)
    fc.op_arm(True, False)
    n_cmd = n_ack = 0
    for i in range(1500):
        msg = random_message(rng)
        decoded = parser.parse_char(msg.pack(client))
        fc.handle(decoded, rng.choice(["gcs", "api", "companion"]))
        if decoded.get_type().startswith("COMMAND_"):
            n_cmd += 1
        if i % 10 == 0:
            clock.advance(0.1)
            fc.advance_to(clock.now())
        out = fc.drain()
        n_ack += sum(1 for o in out if o.msg.get_type() == "COMMAND_ACK")
        for o in out:                                  # everything queued must pack
            o.msg.pack(mav.MAVLink(None, 3, 1))
    assert n_cmd > 200 and n_ack == n_cmd
    s = fc.state
    assert np.all(np.isfinite(s.p_ned_m)) and np.all(np.isfinite(s.v_ned_mps))
    assert all(math.isfinite(fc.params[d.name]) for d in fc.params.defs)
