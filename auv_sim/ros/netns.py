"""One computer per vehicle on one machine: Linux network namespaces joined by a private bridge.

``python -m auv_sim.bringup --hosts netns`` gives the simulator, the monitor and the recorder (the bringup
process itself) one network namespace, ``auvf<pid>-sim``, and each vehicle's controller its own,
``auvf<pid>-v<N>``. Each has one interface ``eth0`` with its own address (:data:`SUBNET`: the simulator's
host ``.0.1``, vehicle N ``.1.(N+1)``), a veth pair whose other end is a port ``v<N>`` (``sim`` for the
simulator's host) of the bridge ``br0`` in a third namespace, ``auvf<pid>-lan``: the fleet's LAN, which
nothing else on the machine is attached to. Fast DDS runs on UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``,
:data:`DDS_ENV`) with multicast discovery over that LAN (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``: the
subnet is the fleet's own), so every message between the simulator and a controller crosses a network
interface, as on a tether or WiFi, and no process opens a shared-memory segment.

A link fault acts on the vehicle's port of the bridge: ``link_down`` takes it down (the vehicle's
computer is cut off: no sensor data in, no commands out), ``link_rate`` shapes both directions with a
token bucket (``tc ... tbf``; this kernel has no ``netem``, so delay and loss come from the sensor model).

Everything is removed on exit (:meth:`Hosts.remove`: deleting a namespace deletes its interfaces, the
bridge with the LAN's); a bringup killed outright leaves its namespaces, which the next bringup's
:func:`sweep` removes (their owner's pid is in their names). Needs root (``ip netns``): without it,
:func:`require_root` is one ConfigError line. No rclpy here.
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
from pathlib import Path

from auv_formation.errors import ConfigError

PREFIX = "auvf"
"""Every namespace of a ``--hosts netns`` bringup is named ``auvf<pid>-<host>``."""
SUBNET = "10.77"
"""The fleet LAN's /16 (private to the LAN namespace, so every bringup can use the same)."""
DDS_ENV = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
"""The environment every process of a ``--hosts netns`` mission runs with (the bringup's own included)."""
NETNS_DIR = Path("/run/netns")
_CLONE_NEWNET = 0x40000000
_OWNED = re.compile(rf"^{PREFIX}(\d+)-")


class NetnsError(ConfigError):
    """A namespace, veth or bridge could not be made (one line: the command and what ``ip`` said)."""


def require_root() -> None:
    """ConfigError (exit 2) unless this process can make network namespaces."""
    if shutil.which("ip") is None:
        raise ConfigError("--hosts netns: needs the ip command (iproute2); install it or drop --hosts")
    if os.geteuid() != 0:
        raise ConfigError("--hosts netns: needs root (ip netns add); run the bringup as root or drop --hosts")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if check and r.returncode != 0:
        raise NetnsError(f"--hosts netns: `ip {' '.join(args)}` failed: {r.stderr.strip() or r.returncode}")
    return r


def namespaces() -> list[str]:
    """Every network namespace on this machine, by name."""
    r = _ip("netns", "list", check=False)
    return [line.split()[0] for line in r.stdout.splitlines() if line.strip()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep() -> list[str]:
    """Remove the namespaces of ``--hosts netns`` bringups that are no longer running (killed outright: their
    own cleanup never ran); returns their names."""
    gone = []
    for name in namespaces():
        m = _OWNED.match(name)
        if m and not _alive(int(m.group(1))):
            _ip("netns", "del", name, check=False)
            gone.append(name)
    return gone


class Hosts:
    """The namespaces, veths and bridge of one mission: :meth:`create`, :meth:`remove` (idempotent)."""

    def __init__(self, vehicles: int, owner: int | None = None) -> None:
        if vehicles > 250:
            raise ConfigError(f"--hosts netns: {vehicles} vehicles; the fleet LAN gives addresses to 250")
        self.tag = f"{PREFIX}{owner if owner is not None else os.getpid()}"
        self.vehicles = vehicles
        self.lan = f"{self.tag}-lan"
        self.sim = f"{self.tag}-sim"
        self.created: list[str] = []

    def host(self, vehicle: int) -> str:
        return f"{self.tag}-v{vehicle}"

    @staticmethod
    def port(vehicle: int | None) -> str:
        """The bridge port of ``vehicle`` (None: the simulator's host)."""
        return "sim" if vehicle is None else f"v{vehicle}"

    @staticmethod
    def address(vehicle: int | None) -> str:
        return f"{SUBNET}.0.1" if vehicle is None else f"{SUBNET}.1.{vehicle + 1}"

    def namespace_of(self, process: str) -> str:
        """The namespace a mission process runs in: ``auvN`` (a controller) on vehicle N's host, everything
        else (simulator, Foxglove bridge) on the simulator's."""
        m = re.fullmatch(r"auv(\d+)", process)
        return self.host(int(m.group(1))) if m else self.sim

    def create(self) -> None:
        """The LAN with its bridge, then every host with its veth on the bridge (lo and eth0 up, a multicast
        route for discovery)."""
        _ip("netns", "add", self.lan)
        self.created.append(self.lan)
        _ip("-n", self.lan, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
        _ip("-n", self.lan, "link", "set", "br0", "up")
        for vehicle in (None, *range(self.vehicles)):
            ns = self.sim if vehicle is None else self.host(vehicle)
            _ip("netns", "add", ns)
            self.created.append(ns)
            port = self.port(vehicle)
            _ip("-n", self.lan, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns)
            _ip("-n", self.lan, "link", "set", port, "master", "br0", "up")
            _ip("-n", ns, "addr", "add", f"{self.address(vehicle)}/16", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")

    def remove(self) -> None:
        """Delete every namespace made (their veths and the bridge go with them)."""
        while self.created:
            _ip("netns", "del", self.created.pop(), check=False)

    def enter(self) -> None:
        """Move this process's thread into the simulator's namespace (before any DDS participant or thread
        of it exists: threads started later inherit it)."""
        fd = os.open(NETNS_DIR / self.sim, os.O_RDONLY)
        try:
            if ctypes.CDLL("libc.so.6", use_errno=True).setns(fd, _CLONE_NEWNET) != 0:
                raise NetnsError(f"--hosts netns: setns into {self.sim}: {os.strerror(ctypes.get_errno())}")
        finally:
            os.close(fd)

    def wrap(self, process: str, argv: list[str]) -> list[str]:
        """``argv`` run in ``process``'s namespace (:meth:`namespace_of`)."""
        return ["ip", "netns", "exec", self.namespace_of(process), *argv]

    # -- link faults ---------------------------------------------------------
    def link(self, vehicle: int, up: bool) -> None:
        """Take vehicle ``vehicle``'s link down, or bring it back."""
        _ip("-n", self.lan, "link", "set", self.port(vehicle), "up" if up else "down")

    def shape(self, vehicle: int, kbit_s: float) -> None:
        """Limit vehicle ``vehicle``'s link to ``kbit_s`` in both directions (a token bucket on each end)."""
        rate = f"{kbit_s:g}kbit"
        for ns, dev in ((self.lan, self.port(vehicle)), (self.host(vehicle), "eth0")):
            r = subprocess.run(
                ["tc", "-n", ns, "qdisc", "replace", "dev", dev, "root", "tbf", "rate", rate]
                + ["burst", "16kb", "latency", "200ms"],
                capture_output=True,
                text=True,
                timeout=10,
            )
            if r.returncode != 0:
                raise NetnsError(f"--hosts netns: tbf on {ns}/{dev}: {r.stderr.strip()}")
