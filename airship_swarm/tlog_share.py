"""The airships' .tlogs across hosts.

Each launcher that records its airships' GCS-link .tlogs serves them on Zenoh under
``airswarm/<swarm>/tlog/<id>`` (a queryable answering with the file as it is on disk), so
`airship-swarm run SCENARIO --host NAME` on the clock's host builds its report from every
airship's own record, wherever the airship flew: the files travel whole over the bus instead of
being rebuilt from MAVLink datagrams a ground station happened to receive.
"""

from __future__ import annotations

from pathlib import Path

import zenoh

from airship_common.bus import swarm_prefix, undeclare_all


def tlog_key(swarm_id: str, airship_id: int | str) -> str:
    """``airswarm/<swarm>/tlog/<id>`` (``*`` for every airship)."""
    return f"{swarm_prefix(swarm_id)}/tlog/{airship_id}"


class TlogServer:
    """Answers queries for the .tlogs of ``paths`` (airship id -> file) with the file's bytes."""

    def __init__(self, session: zenoh.Session, swarm_id: str, paths: dict[int, Path]) -> None:
        self.paths = dict(paths)
        self._queryables = [
            session.declare_queryable(tlog_key(swarm_id, i), lambda q, p=p: self._serve(q, p))
            for i, p in self.paths.items()
        ]

    @staticmethod
    def _serve(query: zenoh.Query, path: Path) -> None:
        try:
            data = path.read_bytes()
        except OSError:
            return   # not written yet: the asker names the airship it did not get
        query.reply(query.key_expr, data)

    def close(self) -> None:
        undeclare_all(self._queryables)
        self._queryables = []


def fetch_tlogs(session: zenoh.Session, swarm_id: str, airship_ids, out_dir: Path,
                timeout_s: float = 60.0) -> dict[int, Path]:
    """Copy the served .tlogs of ``airship_ids`` into ``out_dir/airship-<id>.tlog`` (one query
    each, ``timeout_s`` wall seconds: a file of tens of MB over a slow link takes a while).
    Raises RuntimeError naming the airships nobody served."""
    out_dir.mkdir(parents=True, exist_ok=True)
    got: dict[int, Path] = {}
    for i in airship_ids:
        for reply in session.get(tlog_key(swarm_id, i), timeout=timeout_s):
            if reply.ok is not None:
                path = out_dir / f"airship-{i}.tlog"
                path.write_bytes(reply.ok.payload.to_bytes())
                got[i] = path
                break
    missing = sorted(set(airship_ids) - set(got))
    if missing:
        raise RuntimeError(f"no .tlog served for airship(s) {missing} within {timeout_s:g} s "
                           "(their host's launcher is gone, or it records none)")
    return got
