"""The production UDP port scheme (docs/mavlink.md). i = airship id (1..254), K = --port-offset.

| link      | the airship sends to (client listens)   | the airship listens on (client may send) |
|-----------|------------------------------------------|------------------------------------------|
| GCS       | 14550 + K (shared by the whole swarm)    | 14550 + K + i                            |
| API       | 15000 + K + i                            | 15300 + K + i                            |
| companion | 15600 + K + i                            | 15900 + K + i                            |

One swarm occupies [14550 + K, 16154 + K]; two swarms side by side need |K1 - K2| >= 1605
(use multiples of 2000). All ports distinct for any ids 1..254, hence for 200 airships.
"""

from __future__ import annotations

from dataclasses import dataclass

GCS_REMOTE = 14550
GCS_LOCAL_BASE = 14550
API_REMOTE_BASE = 15000
API_LOCAL_BASE = 15300
COMPANION_REMOTE_BASE = 15600
COMPANION_LOCAL_BASE = 15900
SWARM_SPAN = COMPANION_LOCAL_BASE + 254 - GCS_REMOTE + 1


@dataclass(frozen=True)
class LinkPorts:
    """(remote, local) UDP ports per link."""

    gcs_remote: int
    gcs_local: int
    api_remote: int
    api_local: int
    companion_remote: int
    companion_local: int

    def all(self) -> list[int]:
        return [self.gcs_remote, self.gcs_local, self.api_remote, self.api_local,
                self.companion_remote, self.companion_local]


def default_ports(airship_id: int, offset: int = 0) -> LinkPorts:
    """Ports of airship `airship_id` in the swarm with port offset `offset`."""
    if not 1 <= airship_id <= 254:
        raise ValueError(f"airship id {airship_id} outside 1..254")
    p = LinkPorts(
        GCS_REMOTE + offset,
        GCS_LOCAL_BASE + offset + airship_id,
        API_REMOTE_BASE + offset + airship_id,
        API_LOCAL_BASE + offset + airship_id,
        COMPANION_REMOTE_BASE + offset + airship_id,
        COMPANION_LOCAL_BASE + offset + airship_id,
    )
    if min(p.all()) < 1024 or max(p.all()) > 65535:
        raise ValueError(f"port offset {offset} puts ports outside 1024..65535")
    return p
