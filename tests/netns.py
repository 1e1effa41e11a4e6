"""Hosts for the tests: Linux network namespaces joined by veth pairs (``ip netns``, root only).

Each namespace has its own addresses and loopback, so DDS between two of them goes over the veth (Fast DDS uses
shared memory only between participants of one host id, which the addresses make differ), and its packet
counters say what crossed. Names carry the test process's PID: pytest-xdist runs two workers at once.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path


class NetnsUnavailableError(Exception):
    """``ip netns`` cannot be used here; the message says why."""


def ip(*args: str) -> str:
    """``ip ARGS``; its output, or CalledProcessError with its stderr."""
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=True).stdout


@dataclass(frozen=True)
class Host:
    """A network namespace with an address on each of its veth ends (the first: ``address``, ``interface``)."""

    netns: str
    addresses: tuple[str, ...]
    interfaces: tuple[str, ...]

    @property
    def address(self) -> str:
        return self.addresses[0]

    @property
    def interface(self) -> str:
        return self.interfaces[0]

    def command(self, args: Sequence[str]) -> list[str]:
        """``args`` run inside this host."""
        return ["ip", "netns", "exec", self.netns, *args]

    def counters(self) -> dict[str, int]:
        """The veth end's packet and byte counters (rx/tx), read inside the namespace."""
        statistics = Path("/sys/class/net") / self.interface / "statistics"
        names = ("rx_packets", "tx_packets", "rx_bytes", "tx_bytes")
        values = subprocess.run(
            self.command(["cat", *(str(statistics / name) for name in names)]), capture_output=True, text=True
        ).stdout.split()
        return dict(zip(names, map(int, values)))

    def pids(self) -> list[int]:
        """The processes running in this namespace."""
        return [int(pid) for pid in ip("netns", "pids", self.netns).split()]

    def set_link(self, up: bool) -> None:
        ip("-n", self.netns, "link", "set", self.interface, "up" if up else "down")


@contextmanager
def linked_hosts(tag: str, pairs: Sequence[tuple[str, str, int]]) -> Iterator[dict[str, Host]]:
    """Namespaces joined by veth pairs: each (left, right, N) a pair on 198.18.0.N/30, left N + 1, right N + 2;
    yields name -> ``Host`` (its ends in the order of ``pairs``). Everything removed after, processes left inside
    killed first. NetnsUnavailableError if ``ip netns`` is not permitted."""
    if shutil.which("ip") is None:
        raise NetnsUnavailableError("no ip command (iproute2)")
    if os.geteuid() != 0:
        raise NetnsUnavailableError("ip netns needs root")
    names = sorted({name for left, right, _ in pairs for name in (left, right)})
    netns = {name: f"cb{name}{tag}" for name in names}
    ends_of: dict[str, list[tuple[str, str]]] = {name: [] for name in names}  # (address, interface) per link
    try:
        for name in names:
            ip("netns", "add", netns[name])
            ip("-n", netns[name], "link", "set", "lo", "up")
        for index, (left, right, network) in enumerate(pairs):
            ends = {left: f"v{left}{index}{tag}"[:15], right: f"v{right}{index}{tag}"[:15]}
            ip("link", "add", ends[left], "type", "veth", "peer", "name", ends[right])
            for offset, name in enumerate((left, right), start=1):
                address = f"198.18.0.{network + offset}"
                ip("link", "set", ends[name], "netns", netns[name])
                ip("-n", netns[name], "addr", "add", f"{address}/30", "dev", ends[name])
                ip("-n", netns[name], "link", "set", ends[name], "up")
                ends_of[name].append((address, ends[name]))
    except subprocess.CalledProcessError as error:
        _remove(netns.values())
        raise NetnsUnavailableError(f"ip {' '.join(error.cmd[1:])}: {error.stderr.strip()}") from None
    hosts = {
        name: Host(netns[name], tuple(a for a, _ in ends), tuple(i for _, i in ends)) for name, ends in ends_of.items()
    }
    try:
        yield hosts
    finally:
        _remove(netns.values())


def _remove(namespaces) -> None:
    for name in namespaces:
        try:
            pids = [int(pid) for pid in ip("netns", "pids", name).split()]
        except subprocess.CalledProcessError:
            continue
        for pid in pids:
            with suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.1 if pids else 0)
        subprocess.run(["ip", "netns", "del", name], capture_output=True, check=False)  # its veth ends go with it
