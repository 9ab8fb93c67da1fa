"""The hub: the graph's one XSUB/XPUB forwarder, registry and last-value cache.

Two threads of its own (and two ZeroMQ I/O threads, one per side of the proxy):

- the proxy thread runs `zmq.proxy_steerable` (in C): publishers' messages from the XSUB go to
  subscribers on the XPUB, and a copy of everything to the capture PUB, which the recorder reads.
  The XSUB subscribes to everything itself, so every message reaches the capture even when no
  node subscribes to it (what lets `record` start from the hub's first message). The copy is
  made only while a recorder is there (a peer connected to the capture socket, or one in the
  hub's process): a copy of every frame is work no graph needs while nothing records. The
  service thread restarts the proxy, with or without the capture, when that changes; whole
  messages wait in the sockets' queues meanwhile, so none is lost;
- the service thread (this one) answers the ROUTER control socket: node heartbeats (the
  registry, expired after HUB_EXPIRY_S without a beat, so `node list` is never stale), latched
  values and the history of topics that keep one (the last N messages), sent by their
  publishers, snapshots of those for new subscribers (dedup by sequence number happens in the
  subscriber), and queries from the CLI tools.
"""

from __future__ import annotations

import collections
import logging
import os
import signal
import threading
import time
import uuid

import zmq
from zmq.auth.thread import ThreadAuthenticator
from zmq.utils.monitor import recv_monitor_message

from liquidlab.messages import codec
from liquidlab.messages.fields import DecodeError

from . import graph, keys
from .errors import GraphConfigError
from .transport import socket_options

HUB_EXPIRY_S = 2.0
CAPTURE_HWM = 100_000
#: One I/O thread per side of the proxy (ZMQ_AFFINITY bitmasks below): a large array is read
#: from its publisher on one while the one before it is written to subscribers on the other.
#: The ZeroMQ guide's rule is one I/O thread per GB/s in or out: the lab moves tens of MB/s,
#: but a burst of back-to-back arrays (`bench graph`: 1.5 GB/s) is past it. One thread here
#: held 400 KB throughput to ×0.6 of a raw proxy, two reached ×0.85 (A/B in the README);
#: 1 KB latency did not move.
HUB_IO_THREADS = 2
PUBLISHERS_SIDE, SUBSCRIBERS_SIDE = 0b01, 0b10

log = logging.getLogger("hub")


class Hub:
    """One graph's hub. `run()` blocks until `stop()` or a signal; returns an exit status."""

    def __init__(self, graph_name: str | None = None, idle_exit_s: float = 0.0, on_bound: list | None = None):
        self.graph = graph.graph_name(graph_name)
        self.endpoints = graph.endpoints(self.graph)
        self.idle_exit_s = idle_exit_s
        self.hub_id = uuid.uuid4().hex
        self.started = time.time()
        self.nodes: dict[str, dict] = {}
        self.latched: dict[str, collections.deque] = {}  # topic -> its last messages (frames), as many as kept
        #: ROUTER identity -> topic prefixes it asked snapshots of (it gets new latched values too)
        self.interest: dict[bytes, set[bytes]] = {}
        self._ctx = zmq.Context(io_threads=HUB_IO_THREADS)
        # False once stop() is called, from then on: a signal that comes while a standby hub
        # takes over (lock taken, sockets not yet bound) must still end it.
        self._running = True
        self._bound = threading.Event()
        self._proxy_error: BaseException | None = None
        #: The capture socket inside the hub process, for a recorder thread that must miss nothing.
        self.capture_inproc = f"inproc://hub-capture-{self.hub_id}"
        self.context = self._ctx
        #: Called with the hub once its sockets are bound, before the service loop (an in-hub
        #: recorder thread connects to `capture_inproc` here).
        self.on_bound = list(on_bound or [])
        #: Called once the proxy has stopped, before the context is terminated (a recorder
        #: thread joins here, after writing what the capture socket still holds).
        self.on_stop: list = []
        #: Set when the proxy has stopped forwarding: nothing more will reach the capture.
        self.stopped = threading.Event()
        #: The ZAP check of a tcp graph with keys (None otherwise): `refused` counts strangers.
        self.gate: keys.Gate | None = None
        #: Recorders in this process (`hold_capture`) and peers connected to the capture socket.
        self.capture_holds = 0
        self.capture_peers = 0
        self._capturing = False  # what the proxy runs with (read by the proxy thread at each start)
        self._proxy_go = threading.Event()  # the on_bound hooks have run (or the hub is stopping)
        self._stopping = False
        self._control: zmq.Socket | None = None  # the proxy's steering socket, used by this thread
        self._capture_events: zmq.Socket | None = None  # the capture socket's monitor

    def run(self) -> int:
        lock_fd = graph.take_hub_lock(self.endpoints)
        if lock_fd is None and self.idle_exit_s:
            log.info("a hub already runs in graph %r", self.graph)
            return 0
        if lock_fd is None:
            # A hub of someone else's serves the graph: stand by, and take over if it dies
            # (a supervised hub must not exit and be respawned in a loop).
            log.info("a hub already runs in graph %r: standing by", self.graph)
            while lock_fd is None and self._running:
                time.sleep(0.2)
                lock_fd = graph.take_hub_lock(self.endpoints)
            if lock_fd is None:
                return 0
        authenticator = proxy = None
        try:
            for path in self.endpoints.socket_files():
                path.unlink(missing_ok=True)  # stale files of a dead hub: the lock proves it is gone
            authenticator = self._authenticator()
            proxy = threading.Thread(target=self._proxy, name="proxy", daemon=True)
            proxy.start()
            if not self._bound.wait(5.0) or self._proxy_error:
                if isinstance(self._proxy_error, graph.GraphError):
                    raise self._proxy_error  # it names the endpoint
                raise graph.GraphError(f"hub could not bind: {self._proxy_error}")
            self._control = self._ctx.socket(zmq.PAIR)
            self._control.connect(f"inproc://hub-control-{self.hub_id}")
            for hook in self.on_bound:
                hook(self)
            self._capturing = self.capture_holds > 0
            self._proxy_go.set()
            self._serve()
            return 0
        finally:
            self._stop_proxy()
            if proxy is not None:
                proxy.join(2.0)  # its sockets closed before ZAP stops: none is left open without it
            for sock in (self._control, self._capture_events):
                if sock is not None:
                    sock.close(linger=0)
            self.stopped.set()
            for hook in self.on_stop:
                hook()
            for path in self.endpoints.socket_files():
                path.unlink(missing_ok=True)
            if self.idle_exit_s:
                _drop_routine_log(self.endpoints.directory / graph.AUTO_HUB_LOG)
            graph.release_hub_lock(self.endpoints, lock_fd)
            if authenticator is not None:
                authenticator.stop()
            self._ctx.term()

    def _authenticator(self) -> ThreadAuthenticator | None:
        """ZAP for a tcp graph with keys, started before any socket binds: a CURVE server with
        no ZAP handler would let in every client key."""
        graph_keys = keys.from_env() if self.endpoints.tcp else None
        if graph_keys is None:
            return None
        if not graph_keys.authorized.is_dir():
            raise GraphConfigError(
                f"{graph_keys.authorized}: no such folder of authorized keys "
                f"(make it with `liquidlab keys {graph_keys.folder}`)"
            )
        self.gate = keys.Gate(graph_keys.authorized, logging.getLogger("hub.auth"))
        authenticator = ThreadAuthenticator(self._ctx, log=logging.getLogger("hub.auth"))
        authenticator.start()
        authenticator.configure_curve_callback(domain=keys.ZAP_DOMAIN.decode(), credentials_provider=self.gate)
        return authenticator

    def stop(self, *_):
        self._running = False

    # -- proxy thread ------------------------------------------------------------------------

    def _proxy(self) -> None:
        sockets: list[zmq.Socket] = []
        try:
            xsub, xpub, capture, control = sockets[:] = [
                self._ctx.socket(kind) for kind in (zmq.XSUB, zmq.XPUB, zmq.PUB, zmq.PAIR)
            ]
            for sock in (xsub, xpub, capture):
                socket_options(sock)
            capture.setsockopt(zmq.SNDHWM, CAPTURE_HWM)
            xsub.setsockopt(zmq.AFFINITY, PUBLISHERS_SIDE)  # before bind: it applies to new connections
            for sock in (xpub, capture):
                sock.setsockopt(zmq.AFFINITY, SUBSCRIBERS_SIDE)
            xpub.setsockopt(zmq.XPUB_VERBOSE, 1)
            graph.bind(xsub, self.endpoints.publish)
            graph.bind(xpub, self.endpoints.subscribe)
            graph.bind(capture, self.endpoints.capture)
            capture.bind(self.capture_inproc)  # an in-hub recorder connects here before any traffic
            control.bind(f"inproc://hub-control-{self.hub_id}")
            xsub.send(b"\x01")  # subscribe to everything: every message reaches the capture
            self._capture_events = capture.get_monitor_socket(zmq.EVENT_ACCEPTED | zmq.EVENT_DISCONNECTED)
        except (zmq.ZMQError, graph.GraphError) as exc:
            self._proxy_error = exc
        self._bound.set()
        try:
            self._proxy_go.wait()
            # Each TERMINATE from `_steer` ends a run between two whole messages; the next one
            # starts with the capture as `_capturing` says by then.
            while self._proxy_error is None and not self._stopping:
                zmq.proxy_steerable(xsub, xpub, capture if self._capturing else None, control)
        except zmq.ContextTerminated:
            pass
        finally:
            # Closed on every path: an open socket would hold the context's term() for ever
            # (a hub whose port was taken printed why, then hung).
            for sock in sockets:
                sock.close(linger=0)

    def _stop_proxy(self) -> None:
        self._stopping = True
        self._proxy_go.set()  # a proxy thread still waiting for the hooks ends at once
        if self._control is not None:
            try:  # not waiting: a proxy that saw `_stopping` first has ended, and no one reads this
                self._control.send(b"TERMINATE", zmq.NOBLOCK)
            except zmq.Again:
                pass

    def hold_capture(self) -> None:
        """Keep the capture copy on for good: a recorder in this process, from an `on_bound` hook
        (before the proxy starts, so it gets the first message)."""
        self.capture_holds += 1

    def _steer(self) -> None:
        """Restart the proxy if whether it should capture has changed."""
        wanted = self.capture_holds > 0 or self.capture_peers > 0
        if wanted != self._capturing:
            self._capturing = wanted
            assert self._control is not None  # run() connects it before the service loop steers
            self._control.send(b"TERMINATE")
            log.info("capture %s (%d recorder connections)", "on" if wanted else "off", self.capture_peers)

    def _capture_event(self) -> None:
        assert self._capture_events is not None  # set by the proxy thread before the service loop polls it
        event = recv_monitor_message(self._capture_events)["event"]
        steps: dict[int, int] = {zmq.EVENT_ACCEPTED: 1, zmq.EVENT_DISCONNECTED: -1}  # (MONITOR_STOPPED: 0)
        step = steps.get(event, 0)
        self.capture_peers = max(0, self.capture_peers + step)
        self._steer()

    # -- service thread ----------------------------------------------------------------------

    def _serve(self) -> None:
        router = self._ctx.socket(zmq.ROUTER)
        try:  # closed on every path, a failed bind included (an open socket holds term())
            socket_options(router)
            router.setsockopt(zmq.ROUTER_MANDATORY, 0)
            graph.bind(router, self.endpoints.control)
            log.info(
                "hub %s serving graph %r at %s",
                self.hub_id[:8],
                self.graph,
                self.endpoints.publish if self.endpoints.tcp else self.endpoints.directory,
            )
            poller = zmq.Poller()
            poller.register(router, zmq.POLLIN)
            poller.register(self._capture_events, zmq.POLLIN)
            idle_since = time.monotonic()
            while self._running:
                ready = dict(poller.poll(200))
                if router in ready:
                    self._drain(router)
                if self._capture_events in ready:
                    self._capture_event()
                self._expire()
                if self.nodes:
                    idle_since = time.monotonic()
                elif self.idle_exit_s and time.monotonic() - idle_since > self.idle_exit_s:
                    log.info("no node for %.0f s: exiting", self.idle_exit_s)
                    return
        finally:
            router.close(linger=0)

    def _drain(self, router: zmq.Socket) -> None:
        while True:
            try:
                frames = router.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            if len(frames) < 2:
                continue
            identity, kind, body = frames[0], frames[1], frames[2:]
            try:
                replies = self._handle(identity, kind, body)
            except (DecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
                log.warning("ignored a bad control message %r: %s", kind[:20], exc)
                continue
            for to, message in replies:
                router.send_multipart([to, *message])

    def _handle(self, identity: bytes, kind: bytes, body: list[bytes]) -> list[tuple[bytes, list[bytes]]]:
        """Replies as (identity, frames) pairs."""
        if kind == b"beat":
            info = codec.unpack(body[0])
            self.nodes[str(info["id"])] = info | {"last_seen": time.monotonic(), "identity": identity}
            return [(identity, [b"beat-ok", codec.pack({"hub": self.hub_id, "subscribed": self.subscribed()})])]
        if kind == b"latch":
            kept, body = int(body[0]), body[1:]
            envelope = codec.parse_envelope(body)
            history = self.latched.get(envelope.topic)
            if history is None or history.maxlen != kept:
                history = self.latched[envelope.topic] = collections.deque(history or (), maxlen=max(1, kept))
            history.append(body)
            # Everyone who asked for this topic gets the new value over the reliable control
            # channel, even if their SUB socket was not yet connected when it was published.
            head = codec.topic_frame(envelope.topic)
            return [
                (who, [b"cached", *body])
                for who, prefixes in self.interest.items()
                if any(head.startswith(p) for p in prefixes)
            ]
        if kind == b"snapshot":
            prefix = codec.unpack(body[0]).encode()
            self.interest.setdefault(identity, set()).add(prefix)
            return [
                (identity, [b"cached", *frames])
                for topic, history in sorted(self.latched.items())
                if codec.topic_frame(topic).startswith(prefix)
                for frames in history
            ]
        if kind == b"bye":
            node = self.nodes.pop(str(codec.unpack(body[0])), None)
            if node is not None:
                self.interest.pop(node["identity"], None)
            return []
        if kind == b"query":
            return [(identity, [b"answer", codec.pack(self.answer(codec.unpack(body[0])))])]
        raise ValueError("unknown request")

    def _expire(self) -> None:
        now = time.monotonic()
        for node_id in [k for k, v in self.nodes.items() if now - v["last_seen"] > HUB_EXPIRY_S]:
            log.info("node %s expired (no heartbeat for %.1f s)", node_id, HUB_EXPIRY_S)
            self.interest.pop(self.nodes.pop(node_id)["identity"], None)

    def subscribed(self) -> list[str]:
        """Every topic or pattern some live node subscribes to."""
        return sorted({s["topic"] for n in self.nodes.values() for s in n.get("subscribes", [])})

    def answer(self, query: dict) -> object:
        what = query.get("what")
        now = time.monotonic()
        if what == "nodes":
            return [
                {k: v for k, v in n.items() if k != "identity"} | {"age": now - n["last_seen"]}
                for n in self.nodes.values()
            ]
        if what == "hub":
            return {
                "id": self.hub_id,
                "pid": os.getpid(),
                "graph": self.graph,
                "started": self.started,
                "latched": sorted(self.latched),
                "directory": str(self.endpoints.directory),
                "endpoints": [
                    self.endpoints.publish,
                    self.endpoints.subscribe,
                    self.endpoints.control,
                    self.endpoints.capture,
                ],
                "refused_clients": None if self.gate is None else self.gate.refused,
                "capturing": self._capturing,
                "capture_connections": self.capture_peers,
            }
        raise ValueError(f"unknown query {what!r}")


def _drop_routine_log(path) -> None:
    """Remove an auto-started hub's log when it says nothing but its INFO lines (it served, it
    exited): what would tell of a failed start, a crash or a warning is kept. The graph's folder
    then goes with the hub (`release_hub_lock`), so short-lived graphs leave nothing behind."""
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return
    if all(" INFO " in line for line in lines if line.strip()):
        path.unlink(missing_ok=True)


def main(idle_exit_s: float = 0.0, graph_name: str | None = None) -> int:
    """Run a hub in this process until SIGINT or SIGTERM."""
    hub = Hub(graph_name, idle_exit_s)
    signal.signal(signal.SIGTERM, hub.stop)
    signal.signal(signal.SIGINT, hub.stop)
    return hub.run()
