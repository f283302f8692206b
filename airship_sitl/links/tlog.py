"""Standard .tlog recording: each record = 8-byte big-endian microseconds since the Unix epoch
(wall time) followed by the raw MAVLink frame (pymavlink, MAVProxy, QGC format)."""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import BinaryIO, Optional

_TS = struct.Struct(">Q")


class TlogWriter:
    """Appends frames to a .tlog file; flushed at most every `flush_s` seconds and on close."""

    def __init__(self, path: str | Path, flush_s: float = 1.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: Optional[BinaryIO] = open(self.path, "ab")
        self._flush_s = flush_s
        self._last_flush = time.monotonic()
        self.frames = 0

    def write(self, frame: bytes, t_unix_s: Optional[float] = None) -> None:
        self.write_many([frame], t_unix_s)

    def write_many(self, frames: list[bytes], t_unix_s: Optional[float] = None) -> None:
        """Records of `frames`, all stamped with wall time `t_unix_s` (s; None = now), in one
        file write."""
        if self._f is None or not frames:
            return
        t = time.time() if t_unix_s is None else t_unix_s
        stamp = _TS.pack(int(t * 1e6) & ~3)
        self._f.write(stamp + stamp.join(frames))  # low 2 bits of the stamp: link number 0
        self.frames += len(frames)
        now = time.monotonic()
        if now - self._last_flush >= self._flush_s:
            self._f.flush()
            self._last_flush = now

    def flush(self) -> None:
        """Write out what is buffered (the runner calls this before each tick's ack, so a
        reader of the file sees every frame sent up to the last acknowledged tick)."""
        if self._f is not None:
            self._f.flush()
            self._last_flush = time.monotonic()

    def close(self) -> None:
        if self._f is not None:
            self._f.flush()
            self._f.close()
            self._f = None
