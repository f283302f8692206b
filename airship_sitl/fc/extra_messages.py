"""MAVLink messages of common.xml that pymavlink 2.4.50's generated dialects lack, written the way
its generated classes are, so the links encode, sign and log them like any other message.

PROTOCOL_VERSION (300): QGroundControl asks every non-ArduPilot vehicle for it on connect
(REQUEST_MESSAGE 300, after AUTOPILOT_VERSION) and, when no answer comes, sets its MAVLink version
to 1.0 for **all** its links: from then on it sends MAVLink 1 frames, which cannot carry extension
fields (MISSION_REQUEST_LIST.mission_type, ...) or message ids above 255 (mavlink/qgroundcontrol
src/Vehicle/InitialConnectStateMachine.cc, MAVLinkProtocol::setVersion). Being a MAVLink 2 only
message, its arrival is the proof that the link carries MAVLink 2.
"""

from __future__ import annotations

import struct
from typing import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mav

MAVLINK_MSG_ID_PROTOCOL_VERSION = 300
PROTOCOL_VERSION_CRC_EXTRA = 217
"""CRC_EXTRA of PROTOCOL_VERSION, from its common.xml fields (pymavlink's generator rule)."""


class MAVLink_protocol_version_message(mav.MAVLink_message):
    """PROTOCOL_VERSION: versions as 100 x major (100 = MAVLink 1, 200 = MAVLink 2); the two
    hashes are the first 8 bytes of the git hashes of the message definitions and of the C
    library (zeros here: this vehicle is built on pymavlink, not the C library)."""

    id = MAVLINK_MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = list(fieldnames)   # already in wire order (no field is wider than 2 B)
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = PROTOCOL_VERSION_CRC_EXTRA
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: Sequence[int] = (0,) * 8, library_version_hash: Sequence[int] = (0,) * 8):
        mav.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav_: "mav.MAVLink", force_mavlink1: bool = False) -> bytes:
        return self._pack(mav_, self.crc_extra, self.unpacker.pack(
            self.version, self.min_version, self.max_version, *self.spec_version_hash,
            *self.library_version_hash), force_mavlink1=force_mavlink1)
