"""Where the protocol modules put the messages they send: one queue, each entry addressed to a
link by name or to every link (None). The runner drains it onto sockets; tests read it."""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple, Optional

from pymavlink.dialects.v20 import ardupilotmega as mav


class Outgoing(NamedTuple):
    # a tuple, not a dataclass: one per message and link, made every tick
    link: Optional[str]   # link name, or None = every link
    msg: Any              # a pymavlink MAVLink_message or a fastpack.PackedMessage


class Outbox:
    """FIFO of outgoing messages."""

    def __init__(self) -> None:
        self._q: deque[Outgoing] = deque()

    def send(self, link: Optional[str], msg: Any) -> None:
        self._q.append(Outgoing(link, msg))

    def statustext(self, severity: int, text: str, link: Optional[str] = None) -> None:
        """STATUSTEXT (<= 50 chars, longer text is cut) to `link` or every link."""
        self.send(link, mav.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

    def drain(self) -> list[Outgoing]:
        out = list(self._q)
        self._q.clear()
        return out

    def __len__(self) -> int:
        return len(self._q)
