"""Streamed messages as packed MAVLink 2 payloads, without a pymavlink message object per send.

`WireFormat(cls)` packs a pymavlink message class's field values (constructor order, the order
`cls(*values)` takes) with the class's own `struct.Struct`, in its wire order, and truncates the
payload's trailing zero bytes as MAVLink 2 does: the payload is byte for byte the one
`cls(*values).pack(mav)` frames. `PackedMessage` carries that payload and the values; a link
frames it with its own header and CRC (`airship_sitl.links.udp.MavlinkCodec.encode`). Whoever
needs a pymavlink message (a signed link, a test reading the outbox) gets it built on first use,
from the same values.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence


class WireFormat:
    """Packing of one pymavlink message class (numeric fields and numeric arrays only)."""

    __slots__ = ("cls", "msgid", "crc_extra", "_pack")

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.msgid: int = cls.id
        self.crc_extra: int = cls.crc_extra
        self._pack: Callable[[Sequence[Any]], bytes] = _wire_order_packer(cls)

    def message(self, values: Sequence[Any]) -> PackedMessage:
        """The message of `values` (constructor order, units as the pymavlink class takes them)."""
        payload = self._pack(values).rstrip(b"\x00") or b"\x00"  # MAVLink 2 keeps >= 1 byte
        return PackedMessage(self, payload, values)


def _wire_order_packer(cls: type) -> Callable[[Sequence[Any]], bytes]:
    """values (constructor order) -> `cls.unpacker.pack(...)` of them in wire order, arrays
    spread, as the generated `cls.pack` does. Compiled once per class: a generic loop would cost
    more than the packing itself."""
    position = {name: i for i, name in enumerate(cls.fieldnames)}
    args = []
    for name, length in zip(cls.ordered_fieldnames, cls.array_lengths):
        i = position[name]
        if cls.fieldtypes[i] == "char":
            raise ValueError(f"{cls.msgname}.{name}: char fields are not supported")
        args.append(f"*v[{i}]" if length else f"v[{i}]")
    # Source from pymavlink's own field tables only (identifiers and integers).
    return eval(f"lambda v: pack({', '.join(args)})", {"pack": cls.unpacker.pack})  # noqa: S307


class PackedMessage:
    """One message as its (truncated) payload; reads like the pymavlink message it stands for."""

    __slots__ = ("fmt", "msgid", "payload", "values", "_msg")

    def __init__(self, fmt: WireFormat, payload: bytes, values: Sequence[Any]) -> None:
        self.fmt = fmt
        self.msgid = fmt.msgid
        self.payload = payload
        self.values = values
        self._msg: Any = None

    def get_msgId(self) -> int:  # noqa: N802 (pymavlink's name)
        return self.msgid

    @property
    def mavlink(self) -> Any:
        """The pymavlink message of the same values (built once, on first use)."""
        if self._msg is None:
            self._msg = self.fmt.cls(*self.values)
        return self._msg

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        """pymavlink's frame of this message on `mav` (its sequence number, signing)."""
        return self.mavlink.pack(mav, force_mavlink1=force_mavlink1)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "_msg":  # copy/pickle probes; an unset slot
            raise AttributeError(name)
        return getattr(self.mavlink, name)

    def __repr__(self) -> str:
        return repr(self.mavlink)

    def __str__(self) -> str:
        return str(self.mavlink)
