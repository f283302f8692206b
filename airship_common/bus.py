"""The swarm bus: what airships, the ground station and the sim clock say to each other over Zenoh.

Key space (all under ``airswarm/<swarm>/``, see docs/transport.md):

- ``airship/<sysid>/mavlink``  raw MAVLink 2 frames of one airship's position messages
  (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE), possibly several frames per sample; a
  formation module stamps each sample with its tick (attachment: sim time in ms, int64 little
  endian) and publishes one every tick, empty when its vehicle sent nothing new;
- ``formation/set``            the uploaded formation set (opaque bytes; late joiners get it);
- ``formation/active``         the active formation: JSON ``{"index": i, "seq": s}``;
- ``presence/<sysid>``         liveliness token of an airship;
- ``clock/...``                the lockstep sim clock (airship_common.lockstep).

Every put carries the same QoS (priority DATA, express, congestion control BLOCK): nothing is
dropped, and samples from one process keep their order on every hop, which the lockstep ordering
argument relies on (docs/transport.md, "Ordering").

``formation/set`` and ``formation/active`` carry a version in the attachment (int64 little
endian; for the active formation it is ``seq``). A subscriber delivers a value only if its
version is newer than the last one it delivered, so the live stream and the late-joiner query
can race without delivering an old value after a new one.
"""

from __future__ import annotations

import json
import logging
import re
import struct
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import zenoh

log = logging.getLogger(__name__)

STAMPLESS = -(2**63)
"""Stamp given to a position sample without one (a publisher that does not stamp): older than
any tick."""


def stamp_of(t_s: float) -> int:
    """The stamp of the tick at sim time t_s (s): its sim time in whole ms (publish_mavlink)."""
    return int(round(t_s * 1000.0))

KEY_ROOT = "airswarm"
MAVLINK_ENCODING = zenoh.Encoding.APPLICATION_OCTET_STREAM.with_schema("mavlink2")
_SWARM_ID_RE = re.compile(r"^[A-Za-z0-9_\-]+$")
_VERSION = struct.Struct("<q")

# One QoS for every sample on the bus (see module docstring).
QOS: dict[str, Any] = {
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "priority": zenoh.Priority.DATA,
    "express": True,
}


def check_swarm_id(swarm_id: str) -> str:
    """A swarm id is one key chunk: letters, digits, '_' and '-'."""
    if not isinstance(swarm_id, str) or not _SWARM_ID_RE.match(swarm_id):
        raise ValueError(f"bad swarm id {swarm_id!r}: use letters, digits, '_' or '-' only")
    return swarm_id


def _check_sysid(sysid: int) -> int:
    if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
        raise ValueError(f"MAVLink system id must be an int in 1..255, got {sysid!r}")
    return sysid


def swarm_prefix(swarm_id: str) -> str:
    """``airswarm/<swarm>``."""
    return f"{KEY_ROOT}/{check_swarm_id(swarm_id)}"


def mavlink_key(swarm_id: str, sysid: int | str) -> str:
    """``airswarm/<swarm>/airship/<sysid>/mavlink``; sysid ``"*"`` for all airships."""
    sid = sysid if sysid == "*" else str(_check_sysid(sysid))  # type: ignore[arg-type]
    return f"{swarm_prefix(swarm_id)}/airship/{sid}/mavlink"


def formation_set_key(swarm_id: str) -> str:
    """``airswarm/<swarm>/formation/set``."""
    return f"{swarm_prefix(swarm_id)}/formation/set"


def formation_active_key(swarm_id: str) -> str:
    """``airswarm/<swarm>/formation/active``."""
    return f"{swarm_prefix(swarm_id)}/formation/active"


def presence_key(swarm_id: str, sysid: int | str) -> str:
    """``airswarm/<swarm>/presence/<sysid>``; sysid ``"*"`` for all airships."""
    sid = sysid if sysid == "*" else str(_check_sysid(sysid))  # type: ignore[arg-type]
    return f"{swarm_prefix(swarm_id)}/presence/{sid}"


def clock_key(swarm_id: str, *chunks: str) -> str:
    """``airswarm/<swarm>/clock/<chunks...>``."""
    return "/".join([swarm_prefix(swarm_id), "clock", *chunks])


def _encode_version(version: int) -> bytes:
    return _VERSION.pack(int(version))


def _decode_version(attachment: zenoh.ZBytes | None) -> int | None:
    if attachment is None:
        return None
    raw = attachment.to_bytes()
    if len(raw) != _VERSION.size:
        return None
    return _VERSION.unpack(raw)[0]


def undeclare_all(entities: Iterable[Any]) -> None:
    """Undeclare zenoh entities (publishers, subscribers, tokens, queryables), ignoring those
    whose session is already closed."""
    for e in entities:
        try:
            e.undeclare()
        except zenoh.ZError:
            pass


def _guarded(callback: Callable[..., None], what: str) -> Callable[..., None]:
    """Wrap a user callback so an exception is logged instead of vanishing in zenoh's thread."""

    def run(*args: Any) -> None:
        try:
            callback(*args)
        except Exception:
            log.exception("callback for %s raised", what)

    return run


class Subscription:
    """Handle of one bus subscription; ``close()`` undeclares it (idempotent)."""

    def __init__(self, entities: list[Any], on_close: Callable[[Subscription], None] | None = None):
        self._entities = entities
        self._on_close = on_close
        self._closed = False

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        undeclare_all(self._entities)
        if self._on_close is not None:
            self._on_close(self)


class LatestFrames(Subscription):
    """Newest MAVLink sample of one airship, polled without blocking (RingChannel(1)).

    Filled by zenoh's receive thread in arrival order, so after a lockstep tick arrived every
    sample that was published before that tick's acks is already here.
    """

    def __init__(self, sub: zenoh.Subscriber, on_close: Callable[[Subscription], None]):
        super().__init__([sub], on_close)
        self._sub = sub

    def take(self) -> bytes | None:
        """The newest sample not taken yet (bytes of one or more MAVLink 2 frames), or None."""
        sample = self._sub.try_recv()
        return None if sample is None else sample.payload.to_bytes()


class _VersionedReceiver:
    """Delivers (payload, version) to a callback once per version, newest only, from two sources."""

    def __init__(self, callback: Callable[[bytes, int], None], what: str):
        self._callback = _guarded(callback, what)
        self._lock = threading.Lock()
        self._last: int | None = None

    def offer(self, payload: bytes, version: int | None) -> None:
        if version is None:
            return
        with self._lock:
            if self._last is not None and version <= self._last:
                return
            self._last = version
            self._callback(payload, version)


class SwarmBus:
    """Typed access to one swarm's keys on an open Zenoh session (the session stays the caller's).

    Callbacks of ``subscribe_mavlink`` run on zenoh's receive thread, in arrival order with the
    lockstep ticks: keep them short (copy the bytes into a queue) and never call the bus from
    them. Formation and presence callbacks run on a Python thread of their own per subscription.
    ``close()`` undeclares everything this object declared; call it before closing the session.
    """

    def __init__(self, session: zenoh.Session, swarm_id: str):
        self.session = session
        self.swarm_id = check_swarm_id(swarm_id)
        self._lock = threading.Lock()
        self._publishers: dict[int, zenoh.Publisher] = {}
        self._subs: list[Subscription] = []
        self._tokens: dict[int, zenoh.LivelinessToken] = {}
        self._served: dict[str, tuple[bytes, int]] = {}
        self._serve_queryables: dict[str, zenoh.Queryable] = {}
        self._last_set_version = 0
        self._closed = False

    # -- MAVLink position stream ------------------------------------------------------------

    def publish_mavlink(self, sysid: int, frames: bytes, stamp_ms: int | None = None) -> None:
        """Publish one sample of airship ``sysid``: one or more concatenated MAVLink 2 frames
        (possibly none), stamped with ``stamp_ms`` (the publisher's tick, sim ms) if given."""
        pub = self._publishers.get(sysid)
        if pub is None:
            with self._lock:
                pub = self._publishers.get(sysid)
                if pub is None:
                    pub = self.session.declare_publisher(
                        mavlink_key(self.swarm_id, sysid), encoding=MAVLINK_ENCODING, **QOS
                    )
                    self._publishers[sysid] = pub
        if stamp_ms is None:
            pub.put(frames)
        else:
            pub.put(frames, attachment=_encode_version(stamp_ms))

    def subscribe_mavlink(self, sysid: int, callback: Callable[[bytes], None]) -> Subscription:
        """Call ``callback(frames)`` for every sample of airship ``sysid``."""
        return self.subscribe_mavlink_stamped(sysid, lambda frames, _stamp: callback(frames))

    def subscribe_mavlink_stamped(
        self, sysid: int, callback: Callable[[bytes, int | None], None]
    ) -> Subscription:
        """Call ``callback(frames, stamp_ms)`` for every sample of airship ``sysid``; stamp_ms is
        the publisher's tick (sim ms, see publish_mavlink) or None for an unstamped sample."""
        cb = _guarded(callback, f"mavlink of {sysid}")
        sub = self.session.declare_subscriber(
            mavlink_key(self.swarm_id, sysid),
            zenoh.handlers.Callback(
                lambda s: cb(s.payload.to_bytes(), _decode_version(s.attachment)), indirect=False
            ),
        )
        return self._track(Subscription([sub], self._untrack))

    def subscribe_all_mavlink(self, callback: Callable[[int, bytes], None]) -> Subscription:
        """Call ``callback(sysid, frames)`` for every airship's samples (ground station, logs)."""
        return self.subscribe_all_mavlink_stamped(lambda sysid, frames, _stamp: callback(sysid, frames))

    def subscribe_all_mavlink_stamped(
        self, callback: Callable[[int, bytes, int | None], None]
    ) -> Subscription:
        """Call ``callback(sysid, frames, stamp_ms)`` for every airship's samples; stamp_ms as in
        subscribe_mavlink_stamped. A reader that must not depend on arrival timing (an obstacle
        sensor in lockstep) keeps the newest sample stamped before its current tick."""
        cb = _guarded(callback, "mavlink of all airships")

        def on_sample(s: zenoh.Sample) -> None:
            try:
                sysid = int(str(s.key_expr).split("/")[-2])
            except ValueError:
                return
            cb(sysid, s.payload.to_bytes(), _decode_version(s.attachment))

        sub = self.session.declare_subscriber(
            mavlink_key(self.swarm_id, "*"), zenoh.handlers.Callback(on_sample, indirect=False)
        )
        return self._track(Subscription([sub], self._untrack))

    def latest_mavlink(self, sysid: int) -> LatestFrames:
        """A poll-only subscription keeping the newest sample of airship ``sysid`` (``.take()``)."""
        sub = self.session.declare_subscriber(
            mavlink_key(self.swarm_id, sysid), zenoh.handlers.RingChannel(1)
        )
        return self._track(LatestFrames(sub, self._untrack))  # type: ignore[return-value]

    # -- presence ---------------------------------------------------------------------------

    def declare_presence(self, sysid: int) -> None:
        """Declare airship ``sysid`` alive until ``withdraw_presence`` or this process dies."""
        key = presence_key(self.swarm_id, sysid)
        with self._lock:
            if sysid not in self._tokens:
                self._tokens[sysid] = self.session.liveliness().declare_token(key)

    def withdraw_presence(self, sysid: int) -> None:
        """Undeclare the presence of ``sysid`` (watchers see it gone)."""
        with self._lock:
            tok = self._tokens.pop(sysid, None)
        if tok is not None:
            tok.undeclare()

    def watch_presence(self, callback: Callable[[int, bool], None]) -> Subscription:
        """Call ``callback(sysid, alive)``: True for every airship already present and each arrival,
        False when one withdraws, crashes (within ~10 ms: its TCP link resets) or hangs (after the
        lease, BusConfig.lease_ms), or when our router goes away."""
        cb = _guarded(callback, "presence")

        def on_sample(s: zenoh.Sample) -> None:
            try:
                sysid = int(str(s.key_expr).rsplit("/", 1)[-1])
            except ValueError:
                return
            cb(sysid, s.kind == zenoh.SampleKind.PUT)

        sub = self.session.liveliness().declare_subscriber(
            presence_key(self.swarm_id, "*"), on_sample, history=True
        )
        return self._track(Subscription([sub], self._untrack))

    def present(self, timeout_s: float = 2.0) -> set[int]:
        """System ids of the airships present right now (a liveliness query)."""
        out: set[int] = set()
        for r in self.session.liveliness().get(presence_key(self.swarm_id, "*"), timeout=timeout_s):
            if r.ok is not None:
                try:
                    out.add(int(str(r.ok.key_expr).rsplit("/", 1)[-1]))
                except ValueError:
                    pass
        return out

    # -- formation set and active formation -------------------------------------------------

    def put_formation_set(self, payload: bytes) -> int:
        """Publish the formation set (opaque bytes); returns its version (ns, strictly increasing).

        Late joiners get it from the launcher's router store (open_router(store=True)) and, while
        this bus is open, from this process as well.
        """
        version = max(time.time_ns(), self._last_set_version + 1)
        self._last_set_version = version
        self._put_versioned(formation_set_key(self.swarm_id), bytes(payload), version)
        return version

    def get_formation_set(self, timeout_s: float = 2.0) -> bytes | None:
        """The newest formation set anyone serves, or None if nobody has one."""
        got = self._get_versioned(formation_set_key(self.swarm_id), timeout_s)
        return None if got is None else got[0]

    def subscribe_formation_set(self, callback: Callable[[bytes], None]) -> Subscription:
        """Call ``callback(payload)`` with the current formation set (if any) and every new one."""
        recv = _VersionedReceiver(lambda p, _v: callback(p), "formation set")
        return self._subscribe_versioned(formation_set_key(self.swarm_id), recv)

    def put_active_formation(self, index: int, seq: int, stamp_ms: int | None = None) -> None:
        """Publish that formation ``index`` is active; ``seq`` increases with every switch.
        ``stamp_ms``: the sim tick of the switch (stamp_of), so that lockstep receivers of the
        same phase act on it at the next tick whoever runs first."""
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise ValueError(f"formation index must be an int >= 0, got {index!r}")
        if isinstance(seq, bool) or not isinstance(seq, int):
            raise ValueError(f"seq must be an int, got {seq!r}")
        d = {"index": index, "seq": seq}
        if stamp_ms is not None:
            d["t_ms"] = int(stamp_ms)
        payload = json.dumps(d).encode()
        self._put_versioned(formation_active_key(self.swarm_id), payload, seq)

    def get_active_formation(self, timeout_s: float = 2.0) -> tuple[int, int] | None:
        """(index, seq) of the newest active formation anyone serves, or None."""
        got = self._get_versioned(formation_active_key(self.swarm_id), timeout_s)
        decoded = None if got is None else _decode_active(got[0])
        return None if decoded is None else decoded[:2]

    def subscribe_active_formation(self, callback: Callable[..., None], *,
                                   stamped: bool = False) -> Subscription:
        """Call ``callback(index, seq)`` with the current active formation and every newer one;
        ``stamped``: ``callback(index, seq, stamp_ms)`` (STAMPLESS when the publisher gave none),
        called on zenoh's receive thread in arrival order with the lockstep ticks (keep it short)."""

        def on_value(payload: bytes, _version: int) -> None:
            decoded = _decode_active(payload)
            if decoded is None:
                return
            if stamped:
                callback(*decoded)
            else:
                callback(*decoded[:2])

        recv = _VersionedReceiver(on_value, "active formation")
        return self._subscribe_versioned(formation_active_key(self.swarm_id), recv, direct=stamped)

    # -- lifecycle --------------------------------------------------------------------------

    def close(self) -> None:
        """Undeclare every publisher, subscription, token and queryable of this bus."""
        if self._closed:
            return
        self._closed = True
        for sub in list(self._subs):
            sub.close()
        with self._lock:
            entities: list[Any] = [
                *self._publishers.values(),
                *self._tokens.values(),
                *self._serve_queryables.values(),
            ]
            self._publishers.clear()
            self._tokens.clear()
            self._serve_queryables.clear()
        undeclare_all(entities)

    def __enter__(self) -> SwarmBus:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- internals --------------------------------------------------------------------------

    def _track(self, sub: Subscription) -> Subscription:
        with self._lock:
            self._subs.append(sub)
        return sub

    def _untrack(self, sub: Subscription) -> None:
        with self._lock:
            if sub in self._subs:
                self._subs.remove(sub)

    def _put_versioned(self, key: str, payload: bytes, version: int) -> None:
        with self._lock:
            self._served[key] = (payload, version)
            if key not in self._serve_queryables:
                self._serve_queryables[key] = self.session.declare_queryable(
                    key, lambda q, k=key: self._serve(q, k)
                )
        self.session.put(key, payload, attachment=_encode_version(version), **QOS)

    def _serve(self, query: zenoh.Query, key: str) -> None:
        with self._lock:
            value = self._served.get(key)
        if value is not None:
            query.reply(key, value[0], attachment=_encode_version(value[1]))

    def _get_versioned(self, key: str, timeout_s: float) -> tuple[bytes, int] | None:
        best: tuple[bytes, int] | None = None
        replies = self.session.get(
            key, consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s
        )
        for r in replies:
            s = r.ok
            if s is None:
                continue
            v = _decode_version(s.attachment)
            if v is not None and (best is None or v > best[1]):
                best = (s.payload.to_bytes(), v)
        return best

    def _subscribe_versioned(self, key: str, recv: _VersionedReceiver,
                             direct: bool = False) -> Subscription:
        # Subscribe before querying: a value put in between arrives on one path or the other,
        # and the version check drops whichever copy comes second.
        def on_sample(s: zenoh.Sample) -> None:
            recv.offer(s.payload.to_bytes(), _decode_version(s.attachment))

        sub = self.session.declare_subscriber(
            key, zenoh.handlers.Callback(on_sample, indirect=False) if direct else on_sample
        )
        handle = self._track(Subscription([sub], self._untrack))
        got = self._get_versioned(key, timeout_s=2.0)
        if got is not None:
            recv.offer(*got)
        return handle


def _decode_active(payload: bytes) -> tuple[int, int, int] | None:
    """(index, seq, stamp_ms or STAMPLESS) of an active-formation payload."""
    try:
        d = json.loads(payload)
        return int(d["index"]), int(d["seq"]), int(d.get("t_ms", STAMPLESS))
    except (ValueError, KeyError, TypeError):
        log.warning("ignoring malformed active-formation payload %r", payload[:80])
        return None


class StateStore:
    """Keeps the newest versioned value of every swarm's ``formation/*`` keys and serves queries.

    Hosted in the router process (open_router(store=True)), so late joiners get the formation set
    and active formation even after the ground station that put them has exited.
    """

    KEY = f"{KEY_ROOT}/*/formation/*"

    def __init__(self, session: zenoh.Session):
        self._lock = threading.Lock()
        self._values: dict[str, tuple[bytes, bytes, int]] = {}
        self._sub = session.declare_subscriber(
            self.KEY, zenoh.handlers.Callback(self._on_sample, indirect=False)
        )
        self._queryable = session.declare_queryable(
            self.KEY, zenoh.handlers.Callback(self._on_query, indirect=False)
        )

    def _on_sample(self, s: zenoh.Sample) -> None:
        v = _decode_version(s.attachment)
        if v is None or s.kind != zenoh.SampleKind.PUT:
            return
        key = str(s.key_expr)
        with self._lock:
            old = self._values.get(key)
            if old is None or v > old[2]:
                self._values[key] = (s.payload.to_bytes(), _encode_version(v), v)

    def _on_query(self, q: zenoh.Query) -> None:
        with self._lock:
            items = list(self._values.items())
        for key, (payload, att, _v) in items:
            if q.key_expr.intersects(key):
                q.reply(key, payload, attachment=att)

    def keys(self) -> list[str]:
        """Keys held right now."""
        with self._lock:
            return sorted(self._values)

    def close(self) -> None:
        undeclare_all((self._queryable, self._sub))
