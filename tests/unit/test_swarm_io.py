"""The SITL's fast reader of other airships' GLOBAL_POSITION_INT frames agrees with pymavlink."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav

from airship_sitl.swarm_io import newest_global_position


def _frames(*msgs, sysid=4) -> bytes:
    enc = mav.MAVLink(None, sysid, 1)
    return b"".join(m.pack(enc) for m in msgs)


def test_reads_the_last_global_position_among_other_frames() -> None:
    buf = _frames(
        mav.MAVLink_global_position_int_message(1000, 414525000, -82910000, 240000, 40000, 10, -5, 0, 9000),
        mav.MAVLink_attitude_message(1000, 0.1, 0.0, 1.5, 0.0, 0.0, 0.0),
        mav.MAVLink_global_position_int_message(1100, 414525123, -82910456, 240500, 40500, 0, 0, 0, 0),
        mav.MAVLink_local_position_ned_message(1100, 1.0, 2.0, -40.0, 0.0, 0.0, 0.0),
    )
    t, lat, lon, alt = newest_global_position(buf)
    assert t == 1100
    assert (lat, lon, alt) == pytest.approx((41.4525123, -8.2910456, 240.5), abs=1e-9)


def test_trailing_zero_truncated_payload_and_garbage() -> None:
    # MAVLink 2 drops trailing zero bytes of the payload (here vx..hdg are zero).
    buf = b"\x00\x13garbage" + _frames(mav.MAVLink_global_position_int_message(7, 1, 2, 3, 0, 0, 0, 0, 0))
    assert newest_global_position(buf) == (7, pytest.approx(1e-7), pytest.approx(2e-7), pytest.approx(3e-3))
    assert newest_global_position(_frames(mav.MAVLink_attitude_message(1, 0, 0, 0, 0, 0, 0))) is None
    assert newest_global_position(buf[:-3]) is None       # a cut-off frame is not read
