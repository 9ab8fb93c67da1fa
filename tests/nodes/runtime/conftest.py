"""What the runtime's tests share: the tcp sockets a set of processes listens on."""

from __future__ import annotations

import ipaddress
import os

import pytest


def listening_addresses(pids) -> set[tuple[str, int]]:
    """(address, port) of every tcp socket in LISTEN state held by one of `pids`, from
    /proc/net/tcp and tcp6 (what `ss -ltnp` reads)."""
    inodes = set()
    for pid in pids:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                parts = line.split()
                local, state, inode = parts[1], parts[3], parts[9]
                if state == "0A" and inode in inodes:  # 0A: LISTEN
                    found.add(_address(local))
    return found


def _address(hex_address: str) -> tuple[str, int]:
    """'0100007F:1D4C' (host-order words of the address, then the port) as ('127.0.0.1', 7500);
    an IPv4-mapped IPv6 address (an IPv6 socket bound to an IPv4 one) as that IPv4 address."""
    host, port = hex_address.split(":")
    raw = bytes.fromhex(host)
    raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    address = ipaddress.ip_address(raw)
    mapped = getattr(address, "ipv4_mapped", None)
    return str(mapped or address), int(port, 16)


@pytest.fixture
def listening():
    """`listening(pids)`: the set of (address, port) those processes listen on."""
    return listening_addresses
