"""The node API: a small class that declares publishers, subscriptions and timers.

    class Talker(Node):
        kind = "talker"
        parameters = (Param("rate", float, 10.0, "messages per second"),)

        def __init__(self, **kw):
            super().__init__(**kw)
            self.pub = self.publisher(topics.POSE)
            self.timer(1 / self.params.rate, self.tick)

`run(Talker)` (nodes/runtime/run.py) is a node's whole ``__main__``. One thread owns all sockets:
`spin()` polls, drains the SUB socket, applies delivery policies, calls callbacks and timers,
and heartbeats to the hub, which keeps the registry (`node list`), latched values and the
subscription table that tells publishers of heavy topics whether anyone listens.
"""

from __future__ import annotations

import collections
import heapq
import logging
import math
import os
import socket
import time
import uuid
from collections.abc import Callable
from typing import Any, ClassVar

import zmq

from liquidlab.messages import codec, topics
from liquidlab.messages.base import Message
from liquidlab.messages.fields import DecodeError

from . import clock, graph, hubspawn, keys
from .params import Param, resolve
from .transport import Publisher, Subscription, Timer, recv_ready, send_frames, socket_options

_RCVTIMEO = int(zmq.RCVTIMEO)  # a plain int: pyzmq's enum constants cost microseconds per use
HEARTBEAT_S = 0.5
HUB_TIMEOUT_S = 2.0
DRAIN_LIMIT = 2000  # messages read per poll round, so timers still run under a flood
DELIVER_LIMIT = 100  # callbacks per subscription per round, for the same reason
ROUTES_KEPT = 1000  # topic frames whose subscriptions are remembered (garbage must not grow it)
UNSENT_LIMIT = 1000  # messages kept while the hub is not (yet) connected
#: How long closed sockets may still send what is queued: none for the SUB; for the PUB and the
#: control DEALER, long enough that a node's last messages reach the hub (over CURVE a 400 KB
#: array takes ~1.5 ms to encrypt, so a burst queues up: with no linger `bench graph` lost its
#: last 80-170 of 500), short enough that a node whose hub is gone still exits.
CLOSE_LINGER_MS = {False: 0, True: 1000}
#: A topic frame's way in: its topic name, the subscriptions it matches, and the one of them that
#: takes its messages alone, if any (Node._new_route).
Route = tuple[str | None, list[Subscription], Subscription | None]


class Node:
    """Base class of every node; see the module docstring."""

    kind: ClassVar[str] = ""
    parameters: ClassVar[tuple[Param, ...]] = ()
    hidden: ClassVar[bool] = False

    def __init__(
        self,
        *,
        name: str | None = None,
        params: dict[str, Any] | None = None,
        remap: dict[str, str] | None = None,
        graph_name: str | None = None,
        auto_hub: bool | None = None,
    ):
        self.name = name or self.kind
        self.params = resolve(self.name, self.parameters, params or {})
        self.log = logging.getLogger(self.name)
        self.graph = graph.graph_name(graph_name)
        self.endpoints = graph.endpoints(self.graph)
        self.remap = dict(remap or {})
        self.publisher_id = f"{self.name}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
        self.auto_hub = (os.environ.get("LIQUIDLAB_LAUNCHED") != "1") if auto_hub is None else auto_hub
        self.started = time.time()
        self.clock = clock.GraphClock(sim=self.params.use_sim_time)
        self._ctx = zmq.Context.instance()
        # XPUB rather than PUB: the hub's subscribe-all arriving tells us the path is up.
        self._pub = self._socket(zmq.XPUB, self.endpoints.publish)
        self._pub_ready = False
        self._arrivals = 0
        self._unsent: collections.deque = collections.deque(maxlen=UNSENT_LIMIT)
        self._sub = self._socket(zmq.SUB, self.endpoints.subscribe)
        self._ctl = self._socket(zmq.DEALER, self.endpoints.control)
        # Polled with zmq_poll itself: zmq.Poller.poll is a Python layer over it, run every round.
        self._poll_items = [(self._sub, zmq.POLLIN), (self._ctl, zmq.POLLIN), (self._pub, zmq.POLLIN)]
        self._hub_items = self._poll_items[1:]
        self._sub_wait_ms = -1  # the SUB socket's RCVTIMEO, as last set (_drain_sub)
        # A request sent to the hub (beat, snapshot, latch) since the last answered beat: until
        # it is answered, a round waits on every socket, not on the SUB alone (spin_once).
        self._hub_owes = False
        self._beat_was_last = False
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        #: topic frame -> its route (_new_route), for the topics seen
        self._routes: dict[bytes, Route] = {}
        self._timers: list[Timer] = []
        self._subscribed: tuple[list[str], set[str]] = ([], set())
        self._hub_id: str | None = None
        self._last_hub_reply = time.monotonic()
        self._last_hub_spawn = 0.0
        self._hub_silent = False  # warned that the hub does not answer (until it does)
        self._resend_to_hub = False  # a latched value or snapshot request was dropped (_control)
        self._next_beat = 0.0
        self._running = False
        self.garbage = 0
        #: Node-specific counters shown by `node info` (e.g. rejected poses).
        self.counters: dict[str, int] = {}
        self._last_count_log: dict[str, float] = {}
        if self.params.use_sim_time:
            self.subscribe(topics.CLOCK, lambda msg: self.clock.set(msg.stamp))

    # -- declaring ---------------------------------------------------------------------------

    def publisher(
        self,
        topic: topics.Topic | str,
        msg_type: type[Message] | None = None,
        latched: bool | None = None,
        heavy: bool | None = None,
    ) -> Publisher:
        """A publisher for a declared Topic (or a name plus a message type)."""
        name, msg_type, spec = self._topic(topic, msg_type)
        pub = Publisher(
            self,
            name,
            msg_type,
            spec.latched if latched is None and spec else bool(latched),
            spec.heavy if heavy is None and spec else bool(heavy),
        )
        self._publishers.append(pub)
        self._next_beat = 0.0  # register at once
        return pub

    def subscribe(
        self,
        topic: topics.Topic | str,
        callback: Callable,
        policy: str | None = None,
        msg_type: type[Message] | None = None,
        raw: bool = False,
    ) -> Subscription:
        """Call `callback(msg)` for messages on `topic` (a name ending in '*' matches a prefix).

        ``raw=True`` delivers ``(envelope, frames)`` undecoded (tools that count or record).
        """
        name, msg_type, spec = self._topic(topic, msg_type)
        sub = Subscription(self, name, msg_type, callback, policy or (spec.policy if spec else "latest"), raw=raw)
        self._sub.setsockopt(zmq.SUBSCRIBE, sub.prefix)
        self._subscriptions.append(sub)
        self._routes.clear()
        self._control([b"snapshot", codec.pack(sub.prefix.decode())])
        self._next_beat = 0.0
        return sub

    def timer(self, period_s: float, callback: Callable[[], None], catch_up: int = 0) -> Timer:
        """Call `callback()` every `period_s` seconds of wall time.

        A late tick is not repeated, unless `catch_up` > 0: then up to that many late ticks are
        made up, so the average rate holds through a slow tick (a video's frame rate).
        """
        if not period_s > 0:
            raise ValueError(f"timer period must be > 0, got {period_s}")
        t = Timer(time.monotonic() + period_s, period_s, callback, catch_up)
        heapq.heappush(self._timers, t)
        return t

    def retime(self, timer: Timer, period_s: float) -> None:
        """Change a timer's period; a shorter one takes effect at once (a node waking from idle)."""
        if timer.period == period_s:
            return
        timer.period = period_s
        timer.due = min(timer.due, time.monotonic() + period_s)
        heapq.heapify(self._timers)

    def now(self) -> int:
        """The graph clock in ns: wall time, or the last /clock stamp with use_sim_time."""
        return self.clock.now()

    def count(self, name: str, reason: str | None = None) -> None:
        """Add one to a node counter; log the reason, at most once a second per counter."""
        self.counters[name] = self.counters.get(name, 0) + 1
        if reason is not None:
            now = time.monotonic()
            if now - self._last_count_log.get(name, 0.0) > 1.0:
                self._last_count_log[name] = now
                self.log.warning("%s: %s (%d so far)", name, reason, self.counters[name])

    def on_shutdown(self) -> None:
        """Called once when the node stops. Override to release resources."""

    # -- running -----------------------------------------------------------------------------

    def spin(self, duration_s: float | None = None) -> None:
        """Run until `stop()` (or for `duration_s`)."""
        self._running = True
        end = None if duration_s is None else time.monotonic() + duration_s
        while self._running and (end is None or time.monotonic() < end):
            self.spin_once(0.1 if end is None else max(0.0, min(0.1, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], Any], timeout_s: float = 10.0) -> bool:
        """Spin until `predicate()` is true (True) or `timeout_s` has passed (False)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.spin_once(min(0.05, max(0.0, end - time.monotonic())))
            if predicate():
                return True
        return False

    def spin_once(self, timeout_s: float = 0.0) -> None:
        """One round: wait up to `timeout_s` (less if a timer is due), then handle everything ready."""
        now = time.monotonic()
        if now >= self._next_beat:
            self._heartbeat(now)
        wait = min(timeout_s, self._next_beat - now)
        idle = True
        for sub in self._subscriptions:  # plain loops on this path: a generator costs a call
            if sub.pending:
                wait, idle = 0.0, False
                break
        if self._timers:
            wait = min(wait, self._timers[0].due - now)
        wait_ms = max(0, math.ceil(wait * 1000))  # ceil: no busy loop under 1 ms
        if idle and wait_ms and self._pub_ready and not self._hub_owes:
            # Nothing is due on the other two sockets (the hub has answered, its subscription is
            # in): wait on the SUB alone, and look at the others once it is done. A blocking
            # read hands a woken node its message 2.2 µs sooner than zmq_poll and a read
            # (paired in place beside a busy core, README).
            self._drain_sub(idle=True, wait_ms=wait_ms)
            events = dict(zmq.zmq_poll(self._hub_items, 0))
        else:
            events = dict(zmq.zmq_poll(self._poll_items, wait_ms))
            if self._sub in events:
                self._drain_sub(idle)
        if self._ctl in events:
            self._drain_ctl()
        if self._pub in events:
            self._drain_pub()
        self._deliver()
        self._run_timers()

    def stop(self) -> None:
        self._running = False

    def close(self) -> None:
        """Say goodbye to the hub and close the sockets."""
        try:
            self.on_shutdown()
        finally:
            try:
                self._ctl.send_multipart([b"bye", codec.pack(self.publisher_id)], zmq.NOBLOCK)
            except zmq.ZMQError:
                pass
            for sock in (self._pub, self._sub, self._ctl):
                sock.close(linger=CLOSE_LINGER_MS[sock is self._pub or sock is self._ctl])

    # -- internals ---------------------------------------------------------------------------

    def _socket(self, kind: int, endpoint: str) -> zmq.Socket:
        sock = self._ctx.socket(kind)
        socket_options(sock)
        graph.connect(sock, endpoint)
        return sock

    def _topic(self, topic, msg_type):
        spec = topic if isinstance(topic, topics.Topic) else None
        name = spec.name if spec else topic
        name = self.remap.get(name, name)
        if spec is None:
            spec = topics.known(name)
        msg_type = msg_type or (spec.type if spec else None)
        return name, msg_type, spec

    def _send(self, frames: list) -> None:
        if not self._pub_ready:
            # Not yet (or no longer) connected to the hub: keep the newest messages and send them
            # when it subscribes, instead of letting the PUB drop them (the slow joiner).
            if len(self._unsent) == self._unsent.maxlen:
                self.counters["unsent_dropped"] = self.counters.get("unsent_dropped", 0) + 1
            self._unsent.append(frames)
            return
        # Large array frames go out without a copy (a fresh 400 KB buffer costs ~100 page faults).
        send_frames(self._pub, frames)

    def _latch(self, frames: list) -> None:
        self._control([b"latch", *frames])

    def _control(self, frames: list) -> None:
        """A request to the hub, never blocking: a DEALER blocks on send when it has no pipe
        (a hub that refused this node's key) or a full one (a hub gone for an hour of
        heartbeats), and a node blocked there ignored even SIGTERM. What is dropped is counted
        and sent again when the hub answers (heartbeats are sent anyway)."""
        self._hub_owes = True
        self._beat_was_last = frames[0] == b"beat"
        try:
            self._ctl.send_multipart(frames, zmq.NOBLOCK)
        except zmq.Again:
            self.counters["control_unsent"] = self.counters.get("control_unsent", 0) + 1
            self._resend_to_hub = True

    def _deliver(self) -> None:
        """Callbacks in arrival order across subscriptions (a /clock tick before the pose that
        followed it), at most DELIVER_LIMIT per subscription per round."""
        waiting = []
        for sub in self._subscriptions:
            if sub.pending:
                waiting.append(sub)
        if len(waiting) <= 1:  # the usual case: no order to keep across subscriptions
            if waiting:
                waiting[0].deliver(DELIVER_LIMIT)
            return
        for _ in range(DELIVER_LIMIT * len(waiting)):
            sub = min(waiting, key=Subscription.next_order)
            if not sub.pending:
                return
            sub.deliver(1)

    def _drain_pub(self) -> None:
        """Subscription messages on the XPUB: the hub's subscribe-all says it is connected."""
        while True:
            try:
                frame = self._pub.recv(zmq.NOBLOCK)
            except zmq.Again:
                break
            if frame[:1] == b"\x01" and len(frame) == 1:
                self._pub_ready = True
            elif frame[:1] == b"\x00" and len(frame) == 1:
                self._pub_ready = False
        while self._pub_ready and self._unsent:
            send_frames(self._pub, self._unsent.popleft())

    def _drain_sub(self, idle: bool = False, wait_ms: int = 0) -> None:
        """Route what the SUB socket holds: zmq_poll has said it holds something, or (`wait_ms`)
        wait up to that many ms on this socket alone for a message first.

        In a round that found nothing pending (`idle`), the first message read goes to the
        callbacks of its `all` subscriptions at once: nothing can be delivered before it, and
        none of its messages is dropped for a newer one, so this is the order and the set that
        `_deliver` would give. It spares a node woken for one message the socket's EVENTS query
        and the queue before its callback. The usual such message, of a topic with one
        subscription, goes its whole way in one call (`Subscription.take`). The wait is here,
        not in a function of its own, for the same reason: a call less between the wake and the
        callback.
        """
        start = 0
        if idle:
            start = 1
            if wait_ms and wait_ms != self._sub_wait_ms:
                self._sub.setsockopt(_RCVTIMEO, wait_ms)
                self._sub_wait_ms = wait_ms
            frames = recv_ready(self._sub, polled=True, wait=wait_ms > 0)
            if frames is None:
                return
            route = self._routes.get(frames[0])
            if route is not None and route[2] is not None and route[2].take(frames):
                self._arrivals += 1
            else:
                self._route(frames, at_once=True)
        for i in range(start, DRAIN_LIMIT):
            frames = recv_ready(self._sub, polled=not i)
            if frames is None:
                return
            self._route(frames)

    def _route(self, frames: list, at_once: bool = False) -> None:
        head = frames[0]  # bytes (recv_ready)
        route = self._routes.get(head)
        if route is None:
            route = self._new_route(head)
        try:
            envelope = codec.parse_envelope(frames, route[0])
        except DecodeError as exc:
            self.garbage += 1
            for sub in route[1]:
                sub.reject(str(exc))
            return
        self._arrivals += 1
        for sub in route[1]:
            sub.offer(envelope, frames, self._arrivals)
        if at_once:
            for sub in route[1]:
                if sub.pending.maxlen is None:  # policy 'all'
                    sub.deliver(1)

    def _new_route(self, head: bytes) -> Route:
        """The subscriptions a topic frame matches, its topic name (None if not a valid topic
        frame: parse_envelope says why) and the one that can `take` its messages alone (the only
        subscription of its topic, policy `all`, decoding); kept for the next message of a valid
        topic."""
        subs = [sub for sub in self._subscriptions if sub.matches(head)]
        alone = subs[0] if len(subs) == 1 and subs[0].pending.maxlen is None and not subs[0].raw else None
        route = codec.topic_of(head), subs, alone
        if route[0] is not None and len(self._routes) < ROUTES_KEPT:
            self._routes[head] = route
        return route

    def _drain_ctl(self) -> None:
        while (frames := recv_ready(self._ctl)) is not None:
            if frames[0] == b"beat-ok":
                # The hub answers in order: no reply to an earlier request is still to come.
                self._hub_owes = self._hub_owes and not self._beat_was_last
                self._on_beat_reply(codec.unpack(frames[1]))
            elif frames[0] == b"cached":
                self._route(frames[1:])

    def _on_beat_reply(self, reply: dict) -> None:
        self._last_hub_reply = time.monotonic()
        if self._hub_silent:
            self._hub_silent = False
            self.log.info("the hub answers again")
        patterns = reply.get("subscribed", [])
        self._subscribed = ([p[:-1] for p in patterns if p.endswith("*")], {p for p in patterns if not p.endswith("*")})
        restarted = self._hub_id is not None and reply.get("hub") != self._hub_id
        self._hub_id = reply.get("hub")
        if restarted or self._resend_to_hub:
            if restarted:
                self.log.info("hub restarted: re-sending latched values and asking for snapshots")
            self._resend_to_hub = False
            for pub in self._publishers:
                if pub.last_frames is not None:
                    self._latch(pub.last_frames)
            for sub in self._subscriptions:
                self._control([b"snapshot", codec.pack(sub.prefix.decode())])

    def _has_subscribers(self, topic: str) -> bool:
        prefixes, exact = self._subscribed
        return topic in exact or any(topic.startswith(p) for p in prefixes)

    def _heartbeat(self, now: float) -> None:
        self._next_beat = now + HEARTBEAT_S
        self._control([b"beat", codec.pack(self.info())])
        if now - self._last_hub_reply > HUB_TIMEOUT_S and now - self._last_hub_spawn > HUB_TIMEOUT_S:
            self._last_hub_spawn = now
            if self.auto_hub and not graph.hub_running(self.graph):
                self.log.warning("no hub in graph %r: starting one", self.graph)
                hubspawn.spawn_hub(self.graph)
            elif not self._hub_silent:
                # Wrong keys, a firewall and a hub that is down all look alike to ZeroMQ: silence.
                self._hub_silent = True
                self.log.warning(
                    "no answer from the hub at %s for %.0f s (is it running? with the same $%s?)",
                    self.endpoints.control,
                    HUB_TIMEOUT_S,
                    keys.KEYS_ENV,
                )

    def _run_timers(self) -> None:
        now = time.monotonic()
        while self._timers and self._timers[0].due <= now:
            t = heapq.heappop(self._timers)
            if t.cancelled:
                continue
            t.advance(now)
            heapq.heappush(self._timers, t)
            t.callback()

    def info(self) -> dict:
        """What the registry shows for this node (`node info`)."""
        return {
            "id": self.publisher_id,
            "name": self.name,
            "kind": self.kind,
            "hidden": self.hidden,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": self.started,
            "graph": self.graph,
            "garbage": self.garbage,
            "counters": dict(self.counters),
            "params": {k: v for k, v in vars(self.params).items()},
            "publishes": [p.info() for p in self._publishers],
            "subscribes": [s.info() for s in self._subscriptions],
        }
