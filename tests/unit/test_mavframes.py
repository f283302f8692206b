"""MAVLink frames found by their headers (airship_common.mavframes)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from airship_common.mavframes import decode_frames, split_frames


def _frames() -> list[bytes]:
    m = mav.MAVLink(None, 7, 1)
    gpi = mav.MAVLink_global_position_int_message(1234, 411780000, -85960000, 120000, 20000, 150, -20, 0, 9000)
    att = mav.MAVLink_attitude_message(1234, 0.1, -0.2, 1.5, 0.0, 0.0, 0.05)
    hb = mav.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3)
    return [bytes(gpi.pack(m)), bytes(att.pack(m)), bytes(hb.pack(m))]


def test_whole_frames_in_order_with_garbage_between_and_a_cut_tail() -> None:
    a, b, c = _frames()
    buf = b"\x00\x13" + a + b"\xaa" + b + c + c[:7]
    got = list(split_frames(buf))
    assert [f for _i, f in got] == [a, b, c]
    assert [i for i, _f in got] == [mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_ATTITUDE,
                                    mav.MAVLINK_MSG_ID_HEARTBEAT]


def test_decoded_like_pymavlinks_parser_and_a_bad_crc_is_dropped_and_counted() -> None:
    a, b, c = _frames()
    bad = bytearray(b)
    bad[-1] ^= 0xFF
    msgs, dropped = decode_frames(mav.MAVLink(None), a + bytes(bad) + c)
    assert dropped == 1
    assert [m.get_type() for m in msgs] == ["GLOBAL_POSITION_INT", "HEARTBEAT"]
    ref = mav.MAVLink(None).parse_buffer(a)
    assert msgs[0].to_dict() == ref[0].to_dict() and msgs[0].get_srcSystem() == 7
    assert bytes(msgs[0].get_msgbuf()) == a


def test_mavlink1_frames_are_found_too() -> None:
    m = mav.MAVLink(None, 3, 1)
    m.WIRE_PROTOCOL_VERSION = "1.0"
    hb = bytes(mav.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3).pack(m, force_mavlink1=True))
    assert hb[0] == 0xFE
    assert [f for _i, f in split_frames(hb + hb)] == [hb, hb]


def test_a_message_outside_the_dialect_comes_back_unknown_not_dropped() -> None:
    from pymavlink.dialects.v20 import ardupilotmega as apm

    ahrs2 = bytes(apm.MAVLink_ahrs2_message(0.0, 0.0, 0.0, 0.0, 0, 0).pack(apm.MAVLink(None, 1, 1)))
    msgs, dropped = decode_frames(mav.MAVLink(None), ahrs2 + _frames()[2])
    assert dropped == 0
    assert isinstance(msgs[0], mav.MAVLink_unknown) and msgs[1].get_type() == "HEARTBEAT"
