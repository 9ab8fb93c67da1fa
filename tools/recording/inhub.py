"""Recording inside the hub process: a thread on the hub's inproc capture socket, connected before
any traffic, so the file holds every message published after the hub started.

`liquidlab run hub --param record=FILE` runs :func:`main`.
"""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Callable
from pathlib import Path

import zmq

from liquidlab.nodes.recording.recorder import Recorder
from liquidlab.nodes.recording.select import TopicFilter
from liquidlab.nodes.runtime.hub import Hub

log = logging.getLogger("hub.record")


def hub_recorder(out: Path, select: TopicFilter | None = None, **options) -> Callable[[Hub], None]:
    """A `Hub(on_bound=[...])` hook that records the hub's capture stream into `out`.

    The recorder's SUB socket connects to ``hub.capture_inproc`` in the hook, before the hub
    serves anyone; its thread ends when the hub terminates its context, after finishing the file.
    """

    def hook(hub: Hub) -> None:
        hub.hold_capture()  # before the proxy starts: its first run makes the copy
        recorder = Recorder(
            Path(out),
            hub.capture_inproc,
            select,
            context=hub.context,
            info={"graph": hub.graph, "hub": hub.hub_id},
            **options,
        )
        thread = threading.Thread(target=_loop, args=(recorder, hub), name="record", daemon=False)
        thread.start()
        hub.on_stop.append(lambda: thread.join(30))  # the file is finished before the hub exits
        log.info("recording %s to %s", recorder.select.describe(), out)

    return hook


def _loop(recorder: Recorder, hub: Hub) -> None:
    # Until the proxy stops nothing is final; then the hub waits (on_stop) while close()
    # writes what the capture socket still holds, and only then terminates its context.
    try:
        while not hub.stopped.is_set():
            recorder.poll(0.1)
    except zmq.ContextTerminated:
        pass  # the hub is gone: what was received is written in close()
    finally:
        recorder.close()
        log.info("recording finished: %d messages in %s", recorder.messages, ", ".join(map(str, recorder.files)))


def main(
    out: str, topics: str = "", exclude: str = "", idle_exit_s: float = 0.0, graph_name: str | None = None, **options
) -> int:
    """Run a hub that records (what `liquidlab run hub --param record=FILE` calls)."""
    hub = Hub(
        graph_name, idle_exit_s, on_bound=[hub_recorder(Path(out), TopicFilter.parse(topics, exclude), **options)]
    )
    signal.signal(signal.SIGTERM, hub.stop)
    signal.signal(signal.SIGINT, hub.stop)
    return hub.run()
