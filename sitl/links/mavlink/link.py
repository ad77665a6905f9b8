"""One MAVLink link of one vehicle: an endpoint, its parsers and encoder, and its services.

Threads: the network thread calls ``receive`` (parse, count, queue on the engine's inbox) and
``heartbeat_floor`` (the services' wall-clock timers); the simulation thread calls ``handle``
(a queued message to the services registered for its id), ``due`` / ``on_tick`` (streams),
the ``tick_hooks`` services asked for (``ticking``) and ``notify`` (the vehicle's events).
Every send goes through one lock (shared by the links a stream table serves) and one pending
datagram (``queue``, ``flush``), so sequence numbers stay monotonic and packets leave in
order; nothing here ever blocks.

The link reaches the vehicle only through its VehiclePort; what each message means is up to
the services (``sitl.links.mavlink.services``).
"""

from __future__ import annotations

import threading
import time
import zlib
from collections.abc import Callable, Sequence
from queue import SimpleQueue
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot.notices import Event
from sitl.engine.snapshot import VehicleSnapshot
from sitl.links.mavlink import forwarding, guard, signing
from sitl.links.mavlink.codec import Encoder, share_unpackers
from sitl.links.mavlink.endpoints import Endpoint, UdpEndpoint
from sitl.links.mavlink.messages import LinkContext, LinkProfile
from sitl.links.mavlink.service_table import LinkServices
from sitl.links.mavlink.services import SERVICES, ServiceFactory
from sitl.links.mavlink.services.base import CommandHandler, SnapshotFn, TickHook

if TYPE_CHECKING:
    from sitl.engine.port import VehiclePort

MAX_DATAGRAM = 1400          # bytes per datagram sent; MAVSDK reads datagrams into 2048 bytes
INBOX_MAX = 4096             # queued messages per Runtime inbox; more are dropped and counted
MAX_PARSERS = 64             # peers come and go (or are spoofed): beyond this, start afresh

class MavlinkLink:
    """A vehicle's MAVLink presence on one endpoint."""

    def __init__(self, endpoint: Endpoint, name: str, vehicle: int, sysid: int,
                 profile: LinkProfile, ctx: LinkContext, inbox: SimpleQueue,
                 port: VehiclePort, tlog: Any | None = None,
                 signing_key: bytes | None = None,
                 services: Sequence[ServiceFactory] = SERVICES) -> None:
        self.endpoint = endpoint
        self.name = name
        self.vehicle = vehicle
        self.sysid = sysid
        self.profile = profile
        self.ctx = ctx
        self.inbox = inbox
        self.port = port
        self.tlog = tlog
        self.lock = threading.Lock()
        self.pending = bytearray()    # packets not sent yet: one datagram (see ``queue``)
        self.pending_since_s = 0.0    # time.monotonic() of the oldest pending packet
        self.encoder = Encoder(sysid, 1)
        # the sequence goes on after the boot beacon's HEARTBEAT, as a client counts losses
        self.encoder.seq = getattr(endpoint, "sent_before", 0) % 256
        self._parsers: dict[Any, mav.MAVLink] = {}
        self.stats = guard.new_counters()
        self.signing_key = signing_key
        if signing_key is not None:
            signing.enable_outgoing(self.encoder, signing_key, zlib.crc32(name.encode()))
        self.tick_hooks: tuple[TickHook, ...] = ()
        self.forward_to: tuple[MavlinkLink, ...] = ()   # the vehicle's other links (forwarding)
        self.seen: set[tuple[int, int]] = set()         # (system, component) heard on this link
        self.services = LinkServices(self, services)   # the lazy ones built on first use
        self._dispatch = self.services.tables.routes
        self._command_owners = self.services.tables.command_owners
        self._bind_entry_points()

    # ----------------------------------------------------------------------- the services
    def command_handler(self, command: int) -> CommandHandler | None:
        """The handler a service registered for MAV_CMD id `command` (None: nobody)."""
        owner = self._command_owners.get(command)
        if owner is None:
            return None
        return self.services[owner].commands[command]  # type: ignore[attr-defined]

    def _bind_entry_points(self) -> None:
        """The runtime's calls, bound straight to the service methods (no extra layer on the
        per-tick path), and the services' hooks in registry order."""
        services = list(self.services.values())
        streams = self._streams = self.services["streams"]
        self.due: Callable[[int], bool] = streams.due
        self.on_tick: Callable[..., None] = streams.send_due
        self.send_heartbeat: Callable[[VehicleSnapshot], None] = \
            self.services["heartbeat"].send
        self.statustext = self.services["statustext"].statustext
        self._event_hooks = tuple(s.on_events for s in services if hasattr(s, "on_events"))
        self._wall_hooks = tuple(s.on_wall for s in services if hasattr(s, "on_wall"))

    def ticking(self, hook: TickHook, on: bool = True) -> None:
        """Simulation thread: run hook(t_us, snapshot) every control period, after the due
        streams, from now on (on) or no more; idle services cost the tick nothing."""
        hooks = [h for h in self.tick_hooks if h != hook]
        if on:
            hooks.append(hook)
        self.tick_hooks = tuple(hooks)

    @property
    def last_snapshot(self) -> VehicleSnapshot | None:
        """The snapshot of the last tick streams were sent at (None before the first)."""
        return self._streams.last_snapshot

    # ------------------------------------------------------------------------------ sending
    def queue(self, buf: bytes) -> None:
        """Caller holds the lock: add one packet to the pending datagram; a full datagram goes
        out first.  The runtime decides when the rest goes (``flush``): every control period
        on a paced clock, every millisecond or so of wall time in free run."""
        pending = self.pending
        if pending and len(pending) + len(buf) > MAX_DATAGRAM:
            self.endpoint.send(bytes(pending))
            pending.clear()
        if not pending:
            self.pending_since_s = time.monotonic()
        pending += buf

    def queue_block(self, block: Any, packets: int, now_s: float) -> None:
        """Caller holds the lock: add a block of whole packets (a stream table's frames of
        one tick, at most MAX_DATAGRAM bytes) as ``queue`` adds one; count them sent."""
        pending = self.pending
        if pending and len(pending) + len(block) > MAX_DATAGRAM:
            self.endpoint.send(bytes(pending))
            pending.clear()
        if not pending:
            self.pending_since_s = now_s
        pending += block
        self.stats["tx"] += packets

    def attach_stream_table(self, table: Any, slot: int) -> None:
        """From now on table sends this link's batched streams (slot: its row there)."""
        self._streams.attach(table, slot)

    def flush(self) -> None:
        """Send the pending packets now (any thread)."""
        with self.lock:
            self._flush_locked()

    def _flush_locked(self) -> None:
        if self.pending:
            self.endpoint.send(bytes(self.pending))
            self.pending.clear()

    def send(self, msg: mav.MAVLink_message) -> None:
        """Encode and send one message now, after the pending ones (any thread), logged in
        the tlog."""
        with self.lock:
            buf = self.encoder.encode(msg)
            self.queue(buf)
            self._flush_locked()
            self.stats["tx"] += 1
            if self.tlog is not None:
                self.tlog.write(buf)

    def pass_through(self, buf: bytes) -> None:
        """Network thread: send a message another link received, bytes unchanged (its
        sender's sequence number and signature), not logged again in the tlog."""
        with self.lock:
            self.queue(buf)
            self._flush_locked()
            self.stats["tx_forwarded"] += 1

    def send_payloads(self, msg_id: int, crc_extra: int, payloads: Sequence[bytes]) -> None:
        """Send many messages of one id from packed payloads (bulk data), several frames per
        datagram, each in the tlog.  Unsigned links only: a signing link sends message
        objects with ``send``."""
        assert self.signing_key is None
        with self.lock:
            for p in payloads:
                buf = self.encoder.frame(msg_id, crc_extra, p)
                self.queue(buf)
                if self.tlog is not None:
                    self.tlog.write(buf)
            self._flush_locked()
            self.stats["tx"] += len(payloads)

    def notify(self, events: list[Event], snapshot: SnapshotFn) -> None:
        """Simulation thread: the vehicle's new notices and mission events, to the services."""
        for hook in self._event_hooks:
            hook(events, snapshot)

    def heartbeat_floor(self) -> None:
        """Network thread: the services' wall-clock timers (the 1 Hz heartbeat floor, the
        counters report)."""
        for hook in self._wall_hooks:
            hook()

    # -------------------------------------------------------------------------- receiving
    def _parser(self, peer: Any) -> mav.MAVLink:
        parser = self._parsers.get(peer)
        if parser is None:
            if len(self._parsers) > MAX_PARSERS:
                self._parsers.clear()
            if self.signing_key is not None:
                parser = signing.VerifyingParser(self.signing_key, self.sysid)
            else:
                parser = mav.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
                parser.robust_parsing = True
            self._parsers[peer] = share_unpackers(parser)
        return parser

    def _parse(self, data: bytes, peer: Any) -> list[mav.MAVLink_message]:
        """The messages in a peer's bytes; malformed input is counted and dropped."""
        parser = self._parser(peer)
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed input even when robust
            msgs = []
            self.stats["rx_bad"] += 1
            self.ctx.rx_errors += 1
            parser.buf, parser.buf_index = bytearray(), 0
        if isinstance(self.endpoint, UdpEndpoint) and parser.buf_len():
            # a frame never spans datagrams: a truncated tail must not swallow the next one
            self.stats["rx_bad"] += 1
            self.ctx.rx_errors += 1
            parser.buf, parser.buf_index = bytearray(), 0
            parser.expected_length = mav.HEADER_LEN_V1 + 2
        return msgs

    def receive(self, data: bytes, peer: Any) -> None:
        """Network thread: parse bytes from a peer, queue valid messages for the sim thread."""
        stats, ctx = self.stats, self.ctx
        for msg in self._parse(data, peer):
            kind = msg.get_type()
            if kind == "BAD_DATA":
                stats["rx_bad"] += 1
                ctx.rx_errors += 1
                continue
            stats["rx"] += 1
            ctx.rx_total += 1
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf())
            if kind.startswith("UNKNOWN_"):
                stats["rx_unknown"] += 1
                continue
            if msg._msgbuf[0] == mav.PROTOCOL_MARKER_V1:
                stats["rx_mavlink1"] += 1
            if msg.get_srcSystem() == 0:
                stats["rx_ignored"] += 1
                continue
            if self.signing_key is not None and not msg._signed and \
                    signing.needs_signature(kind):
                stats["rx_unsigned"] += 1   # unsigned or wrongly signed: never acted on
                ctx.rx_rejected += 1
                continue
            forwarding.saw(self, msg)
            if self.forward_to:
                forwarding.forward(self, msg)
            if self.inbox.qsize() >= INBOX_MAX:
                stats["rx_dropped"] += 1
                ctx.rx_dropped += 1
                continue
            self.inbox.put((self, msg))

    def refused(self) -> None:
        """Count a message refused for its content (bad value, unknown name, ...)."""
        self.stats["rx_refused"] += 1
        self.ctx.rx_refused += 1

    # --------------------------------------------------------------- acting (sim thread)
    def handle(self, msg: mav.MAVLink_message) -> None:
        """Simulation thread: hand a queued message addressed to this vehicle (system id 0 or
        ours, component 0 or 1) to the services registered for its id."""
        route = self._dispatch.get(msg.get_msgId())
        if route is None:
            return
        system, component, names = route
        if system is not None:
            comp = getattr(msg, component) if component is not None else None
            if getattr(msg, system) not in (0, self.sysid) or comp not in (None, 0, 1):
                self.stats["rx_ignored"] += 1
                return
        services = self.services
        for name in names:
            services[name].handle(msg)
