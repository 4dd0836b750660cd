"""Linux network namespaces for the tests across hosts (docs/runtime.md, "Across hosts").

:class:`Namespaces` makes one namespace per "host", joined by a bridge in the first one (its
address ``10.77.0.1``, the others ``10.77.0.2``, ``10.77.0.3``...), each with its loopback up,
and deletes them on the way out. Run as a script inside the first namespace, this file drives a
deployment across them (``drive``): the same as ``netguide run``, and once every process is
ready it records, for each child, its network namespace and the peers of its TCP connections.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

SUBNET = "10.77.0"
#: ``PORT:PERCENT``: the driver drops that share of the UDP packets once the run is ready
DROP_ENV = "NG_TEST_DROP"
#: when set, the driver SIGKILLs itself once every process is ready
DIE_ENV = "NG_TEST_DIE"


def address(i: int) -> str:
    return f"{SUBNET}.{i + 1}"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


def namespaces_unavailable() -> str | None:
    """Why namespaces cannot be made here (``None``: they can)."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"ngprobe{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except (subprocess.CalledProcessError, OSError) as err:
        return f"`ip netns add` failed: {err}"
    _ip("netns", "del", probe)
    return None


@contextmanager
def namespaces(count: int) -> Iterator[list[str]]:
    """``count`` namespaces on one bridge (see the module); removed on the way out."""
    tag = f"{os.getpid() % 100000}"
    names = [f"ngt{tag}h{i}" for i in range(count)]
    made: list[str] = []
    try:
        for name in names:
            _ip("netns", "add", name)
            made.append(name)
            _ip("-n", name, "link", "set", "lo", "up")
        hub = names[0]
        _ip("-n", hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", hub, "addr", "add", f"{address(0)}/24", "dev", "br0")
        _ip("-n", hub, "link", "set", "br0", "up")
        for i, name in enumerate(names[1:], start=1):
            near, far = f"v{tag}a{i}", f"v{tag}b{i}"
            _ip("-n", hub, "link", "add", near, "type", "veth", "peer", "name", far, "netns", name)
            _ip("-n", hub, "link", "set", near, "master", "br0")
            _ip("-n", hub, "link", "set", near, "up")
            _ip("-n", name, "addr", "add", f"{address(i)}/24", "dev", far)
            _ip("-n", name, "link", "set", far, "up")
        yield names
    finally:
        for name in made:
            subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=30)


def in_ns(ns: str, *cmd: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]


def pids_in(ns: str) -> list[int]:
    """Every process in namespace ``ns`` (``ip netns pids``)."""
    out = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True, timeout=30)
    return [int(p) for p in out.stdout.split()]


# -- run inside the first namespace -------------------------------------------------------------


def _peers(pid: int) -> list[str]:
    """The remote ``address:port`` of every established TCP connection of ``pid``."""
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
        lines = Path(f"/proc/{pid}/net/tcp").read_text().splitlines()[1:]
    except OSError:
        return []
    out = []
    for line in lines:
        f = line.split()
        if f[3] != "01" or f[9] not in inodes:  # 01: ESTABLISHED
            continue
        host, port = f[2].split(":")
        ip = ".".join(str(int(host[i : i + 2], 16)) for i in (6, 4, 2, 0))
        out.append(f"{ip}:{int(port, 16)}")
    return sorted(out)


def _netns(pid: int) -> int:
    return os.stat(f"/proc/{pid}/ns/net").st_ino


def drive(config: str, out: str, result: str) -> int:
    """``netguide run CONFIG --out OUT``, writing what every child is connected to into
    ``RESULT`` (JSON) once every process is ready."""
    from netguide.launch.config.model import load_config
    from netguide.launch.errors import RunFailed
    from netguide.launch.missions.navigate.deploy import spread_over_hosts
    from netguide.launch.navigation.deploy import Deployment
    from netguide.launch.navigation.simulate import build_network
    from netguide.launch.scenarios import build_problem
    from netguide.runtime.faults import parse_faults

    cfg = load_config(config)
    problem = build_problem(cfg, None)
    network = build_network(cfg, problem)
    dep = Deployment(cfg, problem, network=network, faults=parse_faults(cfg.faults), out=Path(out))
    spread_over_hosts(dep, cfg)
    seen: dict[str, Any] = {}

    def on_ready(d: Deployment) -> None:
        for name, pid in d.sup.pids().items():  # type: ignore[union-attr]
            seen[name] = {
                "host": d.placement[name],
                "pid": pid,
                "netns": _netns(pid),
                "peers": _peers(pid),
            }
        seen["orchestrator"] = {"netns": _netns(os.getpid())}
        if os.environ.get(DIE_ENV):  # the orchestrator dies at once, leaving every host
            os.kill(os.getpid(), signal.SIGKILL)
        if os.environ.get(DROP_ENV):  # the loss starts now (see drop_packets)
            port, percent = os.environ[DROP_ENV].split(":")
            drop_packets(None, int(port), int(percent))

    dep.on_ready = on_ready
    try:
        dep.run()
    except RunFailed as err:  # stuck or failed: the run directory says why
        print(f"run failed: {err}", file=sys.stderr)
    summary = json.loads((Path(out) / "summary.json").read_text())
    Path(result).write_text(json.dumps({"children": seen, "summary": summary}))
    return 0


def drop_packets(ns: str | None, port: int, percent: int) -> None:
    """In namespace ``ns`` (``None``: this one), count every UDP packet to or from ``port``
    and drop ``percent`` % of them at random, both ways (nftables ``numgen random``). The
    driver starts the loss once every process is ready when ``$NG_TEST_DROP`` is
    ``PORT:PERCENT``: Zenoh declares subscribers and tokens once, and over a lossy ``udp/``
    link a lost declaration is never sent again, so the start-up would not finish."""
    rules = f"""
table inet ngloss {{
  chain input {{
    type filter hook input priority 0; policy accept;
    udp dport {port} counter
    udp dport {port} numgen random mod 100 < {percent} counter drop
  }}
  chain output {{
    type filter hook output priority 0; policy accept;
    udp sport {port} counter
    udp sport {port} numgen random mod 100 < {percent} counter drop
  }}
}}
"""
    cmd = ["nft", "-f", "-"] if ns is None else in_ns(ns, "nft", "-f", "-")
    subprocess.run(cmd, input=rules.encode(), check=True, timeout=30)


def packet_counts(ns: str) -> dict[str, int]:
    """``seen`` and ``dropped`` UDP packets of :func:`drop_packets`' rules."""
    out = subprocess.run(
        in_ns(ns, "nft", "-j", "list", "table", "inet", "ngloss"),
        check=True,
        capture_output=True,
        timeout=30,
    )
    seen = dropped = 0
    for item in json.loads(out.stdout)["nftables"]:
        rule = item.get("rule")
        if rule is None:
            continue
        exprs = rule["expr"]
        packets = next(e["counter"]["packets"] for e in exprs if "counter" in e)
        if any("drop" in e for e in exprs):
            dropped += packets
        else:
            seen += packets
    return {"seen": seen, "dropped": dropped}


if __name__ == "__main__":
    import logging

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("netguide").setLevel(logging.INFO)
    sys.exit(drive(*sys.argv[1:4]))
