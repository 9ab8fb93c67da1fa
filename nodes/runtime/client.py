"""Asking a graph's hub about itself (what `node list`, `topic list` and `topic info` show)."""

from __future__ import annotations

import zmq

from liquidlab.messages import codec

from . import graph
from .errors import GraphError
from .transport import socket_options


def query(what: str, graph_name: str | None = None, timeout_s: float = 2.0):
    """The hub's answer to a query ("nodes", "hub"); GraphError if no hub answers in time."""
    name = graph.graph_name(graph_name)
    if not graph.hub_running(name):
        raise GraphError(f"no hub is running in graph {name!r} (start one with `liquidlab run hub` or any node)")
    ctx: zmq.Context = zmq.Context.instance()
    sock = ctx.socket(zmq.DEALER)
    socket_options(sock)
    try:
        ep = graph.endpoints(name)
        graph.connect(sock, ep.control)
        try:  # never blocking: a hub that refused this key leaves the DEALER no pipe to send on
            sock.send_multipart([b"query", codec.pack({"what": what})], zmq.NOBLOCK)
        except zmq.Again:
            pass  # answered below as a hub that does not answer
        if not sock.poll(int(timeout_s * 1000)):
            where = f" at {ep.control} (is it running there, with the same keys?)" if ep.tcp else ""
            raise GraphError(f"the hub of graph {name!r} did not answer within {timeout_s} s{where}")
        kind, body = sock.recv_multipart()[:2]
        return codec.unpack(body)
    finally:
        sock.close(linger=0)


def topic_table(nodes: list[dict]) -> dict[str, dict]:
    """Topic name -> {type, publishers: [...], subscribers: [...]} from the registry's node entries."""
    table: dict[str, dict] = {}
    for node in nodes:
        for pub in node.get("publishes", []):
            entry = table.setdefault(pub["topic"], {"type": pub["type"], "publishers": [], "subscribers": []})
            entry["type"] = pub["type"]
            entry["publishers"].append({"node": node["name"], "pid": node["pid"], **pub})
        for sub in node.get("subscribes", []):
            entry = table.setdefault(sub["topic"], {"type": sub["type"], "publishers": [], "subscribers": []})
            entry["subscribers"].append({"node": node["name"], "pid": node["pid"], "hidden": node["hidden"], **sub})
    return table
