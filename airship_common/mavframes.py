"""MAVLink frames in a byte buffer, found by their headers (no pymavlink parser state).

A UDP datagram of a MAVLink link holds whole frames, and a .tlog record holds one: walking the
headers and handing each frame to ``MAVLink.decode`` (which checks the CRC and the signature)
skips pymavlink's byte-stream parser, a third of the formation module's MAVLink cost
(benchmarks/README.md). For a byte stream (serial, TCP) use pymavlink's parser.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

V2_MAGIC = 0xFD
V1_MAGIC = 0xFE
V2_HEADER = 10
V1_HEADER = 6
CRC_LEN = 2
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01


def frame_len_and_id(buf: bytes, at: int) -> tuple[int, int] | None:
    """(frame length in bytes, message id) of the frame starting at ``buf[at]``, None if the byte
    there is no MAVLink magic or the header itself is cut off."""
    magic = buf[at]
    if magic == V2_MAGIC:
        if at + V2_HEADER > len(buf):
            return None
        plen, incompat = buf[at + 1], buf[at + 2]
        n = V2_HEADER + plen + CRC_LEN + (SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0)
        return n, buf[at + 7] | (buf[at + 8] << 8) | (buf[at + 9] << 16)
    if magic == V1_MAGIC:
        if at + V1_HEADER > len(buf):
            return None
        return V1_HEADER + buf[at + 1] + CRC_LEN, buf[at + 5]
    return None


def split_frames(buf: bytes) -> Iterator[tuple[int, bytes]]:
    """(message id, frame bytes) of every whole frame in ``buf``, in order. Bytes that start no
    frame are skipped one at a time (resync); a frame cut off by the end of ``buf`` is dropped."""
    at, n = 0, len(buf)
    while at < n:
        head = frame_len_and_id(buf, at)
        if head is None:
            at += 1
            continue
        length, msgid = head
        if at + length > n:
            return
        yield msgid, buf[at:at + length]
        at += length


MAX_DATAGRAM_BYTES = 1400
"""Frames per UDP datagram up to this size: below the Ethernet MTU and MAVSDK's 2 kB receive
buffer (pymavlink, MAVProxy, MAVSDK and QGroundControl parse every frame of a datagram)."""


def datagrams(frames: Iterable[bytes], max_bytes: int = MAX_DATAGRAM_BYTES) -> list[bytes]:
    """Whole frames, in order, joined into as few datagrams of at most ``max_bytes`` as fit (a
    frame longer than that alone in one)."""
    grams: list[bytes] = []
    cur: list[bytes] = []
    size = 0
    for f in frames:
        if cur and size + len(f) > max_bytes:
            grams.append(b"".join(cur))
            cur, size = [], 0
        cur.append(f)
        size += len(f)
    if cur:
        grams.append(b"".join(cur))
    return grams


def read_datagrams(conn) -> Iterator[bytes]:
    """Each datagram queued on a pymavlink UDP connection (``mavutil.mavudp``), without
    blocking, until none is left. Read through its ``recv`` so that a ``udpin`` end still learns
    where its peers are (it replies there)."""
    while True:
        data = conn.recv()
        if not data:
            return
        yield data


def sender_of(frame: bytes) -> tuple[int, int]:
    """(system id, component id) in the header of one whole frame."""
    return (frame[5], frame[6]) if frame[0] == V2_MAGIC else (frame[3], frame[4])


def decode_frame(mav, frame: bytes):
    """One whole frame decoded by the pymavlink ``MAVLink`` object ``mav`` (its dialect, CRC and
    signing checks); None if it refuses the frame (bad CRC or signature). A message id outside
    the dialect comes back as pymavlink's MAVLink_unknown, as from its parser."""
    try:
        return mav.decode(bytearray(frame))
    except Exception:  # pymavlink raises MAVError, struct.error, KeyError... on bad frames
        return None


def decode_frames(mav, buf: bytes) -> tuple[list, int]:
    """([message, ...], frames dropped) of the whole frames in ``buf`` (decode_frame each)."""
    out, dropped = [], 0
    for _msgid, frame in split_frames(buf):
        msg = decode_frame(mav, frame)
        if msg is None:
            dropped += 1
        else:
            out.append(msg)
    return out, dropped
