"""Fast DDS shared-memory files that processes killed outright (SIGKILL, a crash) leave in ``/dev/shm``.

A Fast DDS participant maps a segment (``fastrtps_<16 hex>``, with a lock file ``..._el`` it holds while
alive) and listens on ports (``fastrtps_port<N>``, a lock file ``..._el`` or ``..._sl`` held by the
listener, and a mutex ``sem.fastrtps_port<N>_mutex``). A process that exits normally removes its own; one
that is killed cannot, and the files stay until the machine reboots (sessions here found about 730 of
them, 44 MB). Port numbers follow the RTPS rule ``7400 + 250 * domain + offset``, so the ports of a ROS
domain are known from its id.

:func:`stale_files` finds what can go: a segment or port whose lock file nobody holds (the rule of Fast
DDS's own ``fastdds shm clean``, checked with ``flock``), and any port of a domain the caller owns and has
stopped every process of. :func:`clean` removes them. Files younger than ``min_age_s`` are left alone (a
process that is starting may not hold its lock yet). No rclpy here.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_SEGMENT = re.compile(r"^fastrtps_([0-9a-f]{16})$")
_PORT = re.compile(r"^fastrtps_port(\d+)$")
_LOCK_SUFFIXES = ("_el", "_sl")
PORT_BASE, DOMAIN_GAIN = 7400, 250
"""RTPS well-known ports: domain d uses 7400 + 250 d .. 7400 + 250 d + 249."""


def port_domain(port: int) -> int | None:
    """The ROS domain id an RTPS port belongs to, or None for a port outside the well-known range."""
    return (port - PORT_BASE) // DOMAIN_GAIN if port >= PORT_BASE else None


def _locked(path: Path) -> bool:
    """Whether a live process holds ``path`` (a Fast DDS lock file) with flock."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)                      # (closing releases the lock if we took it)
    return False


def _old(path: Path, now: float, min_age_s: float) -> bool:
    try:
        return now - path.stat().st_mtime >= min_age_s
    except OSError:
        return False


def stale_files(domains: set[int] | frozenset[int] = frozenset(), shm_dir: Path = SHM_DIR,
                min_age_s: float = 1.0) -> list[Path]:
    """Fast DDS files in ``shm_dir`` that no live process uses.

    ``domains``: ROS domains whose every process is known to be stopped; their ports go even without a
    lock file (a killed writer leaves a port it merely sent to, which has none).
    """
    try:
        names = set(os.listdir(shm_dir))
    except OSError:
        return []
    now = time.time()
    out: list[Path] = []
    for name in sorted(names):
        seg, port = _SEGMENT.match(name), _PORT.match(name)
        if not (seg or port):
            continue
        path = shm_dir / name
        locks = [shm_dir / (name + s) for s in _LOCK_SUFFIXES if name + s in names]
        if any(_locked(lock) for lock in locks) or not _old(path, now, min_age_s):
            continue
        ours = port is not None and port_domain(int(port.group(1))) in domains
        if not locks and not ours:
            continue                      # no lock to ask and not our domain: it may be somebody's
        out += [path, *locks]
        if port is not None and f"sem.{name}_mutex" in names:
            out.append(shm_dir / f"sem.{name}_mutex")
    # Lock files whose segment or port is already gone.
    for name in sorted(names):
        for s in _LOCK_SUFFIXES:
            base = name[:-len(s)]
            if name.endswith(s) and (_SEGMENT.match(base) or _PORT.match(base)) and base not in names:
                path = shm_dir / name
                if not _locked(path) and _old(path, now, min_age_s):
                    out.append(path)
    return out


def clean(domains: set[int] | frozenset[int] = frozenset(), shm_dir: Path = SHM_DIR, min_age_s: float = 1.0) -> int:
    """Remove :func:`stale_files`; returns how many were removed."""
    removed = 0
    for path in stale_files(domains, shm_dir, min_age_s):
        try:
            path.unlink()
            removed += 1
        except OSError:
            pass
    return removed
