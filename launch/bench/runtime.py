"""Runtime measurements, run by hand: ``python -m netguide.launch.bench.runtime [--children N]``.

- start-up: fork server ready (imports done), then ``N`` probe children forked, each with its
  own Zenoh client session and liveliness token, until the orchestrator has seen every token;
- memory: RSS and PSS (proportional share: pages shared after the fork are split among the
  processes sharing them) summed over the children, and of the fork server;
- fan-out: ``ctl/tick`` to all ``N`` children and their ``N`` heartbeats back, rounds per
  second and messages delivered per second;
- point to point: one client publishing to another through the router (BLOCK), messages/s;
- the network floor (:func:`network_floor`): one client's message to another through the
  router and straight back, half the round trip (one hop, the codec included), median ms.

:func:`measure` returns the figures as a dict (for ``netguide bench runtime --children``);
:func:`main` prints them. The scaling table of whole runs is :mod:`netguide.launch.bench.scaling`.
"""

from __future__ import annotations

import argparse
import json
import queue
import statistics
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from netguide.launch.deploy.memory import memory_kib
from netguide.runtime.keys import Keys
from netguide.runtime.session import Router
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import MessageFactory, Ping, Tick
from netguide.runtime.zenoh_transport import ZenohTransport


def measure(children: int = 125, rounds: int = 200, messages: int = 20000) -> dict[str, Any]:
    from netguide.launch.deploy.supervisor import Supervisor

    run = "bench"
    keys = Keys(run)
    out: dict[str, Any] = {"children": children}
    with Router() as router:
        orch = ZenohTransport.on_router(router, "orchestrator/0", run)
        inbox: queue.Queue[Any] = queue.Queue()
        orch.subscribe_liveliness(keys.alive_expr(), inbox)
        hb = orch.subscribe(keys.metrics_expr())
        t0 = time.perf_counter()
        with Supervisor() as sup:
            out["forkserver_ready_s"] = time.perf_counter() - t0
            out["forkserver_imports_s"] = sup.preload_s
            sup.watch_exits(inbox)
            t1 = time.perf_counter()
            for i in range(children):
                cfg = {"spec": router.client_spec().to_dict(), "run": run, "role": "probe", "id": i}
                sup.spawn(f"probe/{i}", "netguide.runtime.probe:probe", cfg)
            out["spawn_s"] = time.perf_counter() - t1
            sup.wait_ready(inbox, {keys.alive("probe", i) for i in range(children)}, 300)
            out["ready_s"] = time.perf_counter() - t1
            out["startup_total_s"] = time.perf_counter() - t0
            pids = list(sup.pids().values())
            mem = memory_kib(pids)
            out["children_rss_mib"] = mem["rss_kib"] / 1024
            out["children_pss_mib"] = mem["pss_kib"] / 1024
            out["child_pss_mib_mean"] = mem["pss_kib"] / 1024 / max(1, children)
            server = memory_kib([sup.server_pid or 0])
            out["forkserver_rss_mib"] = server["rss_kib"] / 1024

            make = MessageFactory(run, "orchestrator/0")
            t2 = time.perf_counter()
            for c in range(rounds):
                orch.publish(keys.ctl("tick"), make(Tick, cycle=c, phase="ctl"))
                for _ in range(children):
                    hb.get(timeout=30)
            dt = time.perf_counter() - t2
            out["fanout_rounds_per_s"] = rounds / dt
            out["fanout_msgs_per_s"] = rounds * 2 * children / dt
            out["fanout_round_ms"] = 1000 * dt / rounds
        orch.close()

        a = ZenohTransport.open(router.client_spec(), "node/1", run)
        b = ZenohTransport.open(router.client_spec(), "node/2", run)
        try:
            q: queue.Queue[Delivery] = b.subscribe(keys.inbox_expr(2))
            key = keys.inbox(2, 1, "info")
            msg = MessageFactory(run, "node/1")(Ping, cycle=0, phase="info")
            if not a.wait_matching(key, 30):
                raise RuntimeError("the benchmark's subscriber never matched")
            t3 = time.perf_counter()
            for _ in range(messages):
                a.publish(key, msg)
            for _ in range(messages):
                q.get(timeout=30)
            out["p2p_msgs_per_s"] = messages / (time.perf_counter() - t3)
        finally:
            a.close()
            b.close()
    return out


def network_floor(hops: int = 1000) -> float:
    """One hop through a local router in ms: the median of half a round trip of a small
    message from one client session to another and back (each way encoded and decoded)."""
    run = "floor"
    keys = Keys(run)
    with Router() as router:
        a = ZenohTransport.open(router.client_spec(), "node/1", run)
        b = ZenohTransport.open(router.client_spec(), "node/2", run)
        try:
            at_b = b.subscribe(keys.inbox_expr(2))
            at_a: queue.Queue[Delivery] = a.subscribe(keys.inbox_expr(1))
            there, back = keys.inbox(2, 1, "info"), keys.inbox(1, 2, "info")
            if not (a.wait_matching(there, 30) and b.wait_matching(back, 30)):
                raise RuntimeError("the floor's subscribers never matched")
            reply = MessageFactory(run, "node/2")(Ping, cycle=0, phase="info")

            def echo() -> None:
                for _ in range(hops + 1):
                    at_b.get(timeout=30)
                    b.publish(back, reply)

            th = threading.Thread(target=echo, daemon=True)
            th.start()
            make = MessageFactory(run, "node/1")
            a.publish(there, make(Ping, cycle=0, phase="info"))  # a first one to warm up
            at_a.get(timeout=30)
            rtt = []
            for c in range(hops):
                msg = make(Ping, cycle=c, phase="info")
                t0 = time.perf_counter()
                a.publish(there, msg)
                at_a.get(timeout=30)
                rtt.append(time.perf_counter() - t0)
            th.join(30)
        finally:
            a.close()
            b.close()
    return 1000.0 * statistics.median(rtt) / 2


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m netguide.launch.bench.runtime")
    parser.add_argument("--children", type=int, default=125)
    parser.add_argument("--rounds", type=int, default=200)
    parser.add_argument("--messages", type=int, default=20000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    figures = measure(args.children, args.rounds, args.messages)
    if args.json:
        sys.stdout.write(json.dumps(figures, indent=2) + "\n")
    else:
        for k, v in figures.items():
            sys.stdout.write(f"{k:24s} {v:.3f}\n" if isinstance(v, float) else f"{k:24s} {v}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
