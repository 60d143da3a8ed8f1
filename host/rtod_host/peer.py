"""The bridge's end of a link session, in Python: a stand-in for the
HUZZAH32 where a test or a benchmark plays the robot over UDP (no boards).

It follows the bridge's rules (firmware/huzzah32/bridge.cpp, docs/protocol.md
"Sessions"): a datagram of a session that is not open here is answered with
a SESSION_STATE challenge; a SESSION_OPEN that echoes the current challenge
opens the session (the host's sequence tracking restarts, the peer's own
datagram counter restarts at 0 and the challenge is used up); in the open
session every datagram goes through the sequence rules. With a `key`, only
datagrams whose tag verifies are considered, and everything sent is tagged.

    peer = BridgePeer()
    for data in host_datagrams:
        accepted, replies = peer.receive(data)   # send the replies to the host
    data = peer.encode(MsgType.TOF, pack_payload(MsgType.TOF, 2294, 0))

or, in process with a link on a MemoryTransport: `peer.serve(transport, link)`
(e.g. after `link.service(0)`: the session opens).
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field

from rtod_link import protocol
from rtod_link.protocol import Datagram, MsgType, ProtocolError, SeqTracker, SessionState


@dataclass
class BridgePeer:
    key: bytes | None = None
    seed: int = 1
    session: int | None = None          # the open session, None: none
    tx_seq: int = 0
    tracker: SeqTracker = field(default_factory=SeqTracker)
    received: list = field(default_factory=list)   # accepted datagrams, by serve()
    counters: dict = field(default_factory=lambda: {
        "malformed": 0, "auth": 0, "old_session": 0, "session_rejected": 0, "challenges": 0, "sessions": 0,
        "duplicate": 0, "stale": 0, "far": 0})

    def __post_init__(self):
        self._rng = random.Random(self.seed)
        self._challenge = 0

    def encode(self, msg_type: int, payload: bytes = b"") -> bytes:
        """One datagram of the open session, with the peer's next SEQ."""
        if self.session is None:
            raise RuntimeError("no session open")
        data = protocol.encode_datagram(msg_type, self.tx_seq, payload, self.session, self.key)
        self.tx_seq += 1
        return data

    def _state(self, state: int, session: int, echo: int, tracked: bool) -> bytes:
        p = protocol.pack_payload(MsgType.SESSION_STATE, state,
                                  self._challenge if state == SessionState.CHALLENGE else 0, echo & 0xFFFFFFFF)
        if tracked:
            return self.encode(MsgType.SESSION_STATE, p)
        return protocol.encode_datagram(MsgType.SESSION_STATE, 0, p, session, self.key)

    def receive(self, data: bytes) -> tuple[Datagram | None, list[bytes]]:
        """One datagram from the host: (the accepted datagram or None, the
        datagrams to send back to the host)."""
        c = self.counters
        try:
            d = protocol.decode_datagram(data, self.key)
        except ProtocolError as e:
            c["auth" if e.reason in ("unauthenticated", "bad_tag") else "malformed"] += 1
            return None, []
        if d.tagged and not self.key:
            c["auth"] += 1
            return None, []
        if self.session is None or d.session != self.session:
            if (d.type == MsgType.SESSION_OPEN and len(d.payload) == 8 and self._challenge
                    and d.fields()[0] == self._challenge and d.session):
                self.session, self.tx_seq, self._challenge = d.session, 0, 0
                self.tracker = SeqTracker()
                self.tracker.check(d.seq)
                c["sessions"] += 1
                return None, [self._state(SessionState.ACCEPTED, d.session, d.seq, True)]
            if d.type == MsgType.SESSION_OPEN:
                if len(d.payload) != 8 or d.fields()[0] != 0:
                    c["session_rejected"] += 1
            else:
                c["old_session"] += 1
            while not self._challenge:
                self._challenge = self._rng.getrandbits(64)
            c["challenges"] += 1
            return None, [self._state(SessionState.CHALLENGE, d.session, d.seq, False)]
        v = self.tracker.check(d.seq)
        if v not in protocol.ACCEPTED_VERDICTS:
            c[v.value] += 1
            return None, []
        if d.type == MsgType.SESSION_OPEN:   # a retry: the ACCEPTED was lost
            return None, [self._state(SessionState.ACCEPTED, d.session, d.seq, True)]
        return d, []

    def serve(self, transport, link, src=("192.168.4.1", 8888)) -> list:
        """In process, with `link` on a MemoryTransport: hand what the link
        sent to this peer and the peer's answers back to the link (from
        `src`) until both are quiet. Returns the messages the link accepted
        meanwhile; what the peer accepted is in `self.received`."""
        got = []
        while True:
            sent = transport.take_sent()
            if not sent:
                return got
            for data, _ in sent:
                d, replies = self.receive(data)
                if d is not None:
                    self.received.append(d)
                for r in replies:
                    transport.deliver(r, src)
            got += link.poll()
