"""One contract, two transports: the in-memory twin and Zenoh through a real loopback router."""

from __future__ import annotations

import queue
from collections.abc import Iterator

import pytest

from netguide.runtime.keys import Keys
from netguide.runtime.session import Router, SessionSpec, zenoh_config
from netguide.runtime.transport import (
    Delivery,
    InMemoryBus,
    LivelinessEvent,
    Transport,
)
from netguide.runtime.wire.messages import (
    Action,
    Info,
    MessageFactory,
    Ping,
    RobotReport,
    pack_reports,
)
from netguide.runtime.zenoh_transport import ZenohTransport

pytestmark = pytest.mark.timeout(60)

RUN = "c1"
K = Keys(RUN)
WAIT = 10.0


def get(q: queue.Queue, timeout: float = WAIT):
    return q.get(timeout=timeout)


def empty_after_marker(q: queue.Queue[Delivery], marker_src: str) -> list[Delivery]:
    """Everything in ``q`` before the marker message from ``marker_src`` arrives."""
    out = []
    while True:
        d = get(q)
        if d.msg.src == marker_src:
            return out
        out.append(d)


class TransportContract:
    """Behaviour every Transport must show; subclasses provide ``make(name)``."""

    def make(self, name: str, run: str | None = RUN) -> Transport:
        raise NotImplementedError

    def test_publish_reaches_matching_subscribers_only(self) -> None:
        a, b, c = self.make("node/1"), self.make("node/2"), self.make("node/3")
        qb = b.subscribe(K.inbox_expr(2))
        qc = c.subscribe(K.inbox_expr(3))
        make = MessageFactory(RUN, "node/1")
        msg = make(
            Info,
            cycle=1,
            phase="info",
            reports=pack_reports(
                [RobotReport(robot=1, vertex=5, prev=None, goal=9, status="active")]
            ),
        )
        assert a.wait_matching(K.inbox(2, 1, "info"), WAIT)
        assert a.wait_matching(K.inbox(3, 1, "info"), WAIT)
        size = a.publish(K.inbox(2, 1, "info"), msg)
        d = get(qb)
        assert d.key == K.inbox(2, 1, "info") and d.msg == msg and d.size == size
        # c sees nothing of it: send c a marker and check it comes first
        a.publish(K.inbox(3, 1, "info"), make(Ping, cycle=1, phase="info"))
        assert get(qc).msg.kind == "ping"
        assert qb.empty()
        assert a.stats.sent["info"] == 2 and b.stats.received["info"] == 1

    def test_order_is_kept_per_publisher(self) -> None:
        a, b = self.make("node/1"), self.make("robot/4")
        q = b.subscribe(K.action(4, 1))
        assert a.wait_matching(K.action(4, 1), WAIT)
        make = MessageFactory(RUN, "node/1")
        for c in range(200):
            a.publish(K.action(4, 1), make(Action, cycle=c, phase="action", robot=4, next=c))
        assert [get(q).msg.cycle for _ in range(200)] == list(range(200))

    def test_wildcards_and_shared_sink(self) -> None:
        a, b = self.make("robot/4"), self.make("node/2")
        sink: queue.Queue[Delivery] = queue.Queue()
        b.subscribe(K.report_expr(2), sink)
        b.subscribe(K.ctl_expr(), sink)
        assert a.wait_matching(K.report(2, 4), WAIT) and a.wait_matching(K.ctl("tick"), WAIT)
        make = MessageFactory(RUN, "robot/4")
        a.publish(K.report(3, 4), make(Ping, cycle=0, phase="report"))  # another node's
        a.publish(K.report(2, 4), make(Ping, cycle=1, phase="report"))
        a.publish(K.ctl("tick"), make(Ping, cycle=2, phase="ctl"))
        assert {get(sink).msg.cycle, get(sink).msg.cycle} == {1, 2}

    def test_garbage_is_dropped_and_counted(self) -> None:
        a, b = self.make("node/1"), self.make("node/2")
        q = b.subscribe(K.inbox_expr(2))
        assert a.wait_matching(K.inbox(2, 1, "info"), WAIT)
        a.publish_bytes(K.inbox(2, 1, "info"), b"\xc1\x00garbage")
        a.publish_bytes(K.inbox(2, 1, "info"), b"\x92\x01\x02")
        make = MessageFactory(RUN, "node/1")
        a.publish(K.inbox(2, 1, "info"), make(Ping, cycle=3, phase="info"))
        assert get(q).msg.cycle == 3
        assert b.stats.dropped["msgpack"] == 1 and b.stats.dropped["schema"] == 1

    def test_other_runs_envelopes_are_dropped(self) -> None:
        a, b = self.make("node/1", run=None), self.make("node/2")
        q = b.subscribe(K.inbox_expr(2))
        assert a.wait_matching(K.inbox(2, 1, "info"), WAIT)
        a.publish(
            K.inbox(2, 1, "info"), MessageFactory("other", "node/1")(Ping, cycle=0, phase="info")
        )
        a.publish(K.inbox(2, 1, "info"), MessageFactory(RUN, "node/1")(Ping, cycle=1, phase="info"))
        assert get(q).msg.cycle == 1
        assert b.stats.dropped["run"] == 1

    def test_oversized_messages_are_refused_by_the_sender(self) -> None:
        a = self.make("node/1")
        a.max_bytes = 64
        msg = MessageFactory(RUN, "node/1")(
            Info,
            cycle=0,
            phase="info",
            reports=pack_reports(
                [
                    RobotReport(robot=i, vertex=i, prev=None, goal=i, status="active")
                    for i in range(20)
                ]
            ),
        )
        with pytest.raises(ValueError, match="exceeds"):
            a.publish(K.inbox(2, 1, "info"), msg)

    def test_liveliness_appears_and_vanishes(self) -> None:
        watcher, a, b = self.make("orchestrator/0"), self.make("node/1"), self.make("node/2")
        a.declare_token(K.alive("node", 1))
        q = watcher.subscribe_liveliness(K.alive_expr(), history=True)
        assert get(q) == LivelinessEvent(K.alive("node", 1), True)  # history
        tok = b.declare_token(K.alive("node", 2))
        assert get(q) == LivelinessEvent(K.alive("node", 2), True)
        tok.undeclare()
        assert get(q) == LivelinessEvent(K.alive("node", 2), False)
        a.close()  # closing a process's transport withdraws its tokens
        assert get(q) == LivelinessEvent(K.alive("node", 1), False)

    def test_wait_matching_sees_a_subscriber(self) -> None:
        a, b = self.make("node/1"), self.make("node/2")
        key = K.inbox(2, 1, "select")
        assert not a.wait_matching(key, 0.05)
        b.subscribe(K.inbox_expr(2))
        assert a.wait_matching(key, WAIT)

    def test_closed_transport_refuses_use(self) -> None:
        a = self.make("node/1")
        a.close()
        a.close()
        with pytest.raises(RuntimeError):
            a.publish(K.ping(1), MessageFactory(RUN, "node/1")(Ping, cycle=0, phase="ping"))


class TestInMemoryTransport(TransportContract):
    @pytest.fixture(autouse=True)
    def _bus(self) -> Iterator[None]:
        self.bus = InMemoryBus()
        self.opened: list[Transport] = []
        yield
        for t in self.opened:
            t.close()

    def make(self, name: str, run: str | None = RUN) -> Transport:
        t = self.bus.transport(name, run)
        self.opened.append(t)
        return t


class TestZenohTransport(TransportContract):
    @pytest.fixture(autouse=True)
    def _router(self, router: Router) -> Iterator[None]:
        self.router = router
        self.opened: list[Transport] = []
        yield
        for t in self.opened:
            t.close()

    def make(self, name: str, run: str | None = RUN) -> Transport:
        t = ZenohTransport.open(self.router.client_spec(), name, run)
        self.opened.append(t)
        return t


def test_two_routers_do_not_mix() -> None:
    with Router() as r1, Router() as r2:
        assert r1.endpoint != r2.endpoint
        keys = Keys("same-run")  # even the same run id on both
        a1 = ZenohTransport.open(r1.client_spec(), "node/1", "same-run")
        a2 = ZenohTransport.open(r2.client_spec(), "node/1", "same-run")
        b1 = ZenohTransport.open(r1.client_spec(), "node/2", "same-run")
        b2 = ZenohTransport.open(r2.client_spec(), "node/2", "same-run")
        try:
            q1, q2 = b1.subscribe(keys.inbox_expr(2)), b2.subscribe(keys.inbox_expr(2))
            assert a1.wait_matching(keys.inbox(2, 1, "info"), WAIT)
            assert a2.wait_matching(keys.inbox(2, 1, "info"), WAIT)
            l1 = b1.subscribe_liveliness(keys.alive_expr())
            a1.declare_token(keys.alive("node", 1))
            assert get(l1).key == keys.alive("node", 1)
            for t, c in ((a1, 1), (a2, 2)):
                msg = MessageFactory("same-run", "node/1")(Ping, cycle=c, phase="info")
                t.publish(keys.inbox(2, 1, "info"), msg)
            assert get(q1).msg.cycle == 1 and get(q2).msg.cycle == 2
            marker = MessageFactory("same-run", "node/1")(Ping, cycle=9, phase="info")
            a1.publish(keys.inbox(2, 1, "info"), marker)
            assert get(q1).msg.cycle == 9
            assert q2.empty() and l1.empty()
        finally:
            for t in (a1, a2, b1, b2):
                t.close()


def test_the_router_session_serves_as_a_transport(router: Router) -> None:
    orch = ZenohTransport.on_router(router, "orchestrator/0", RUN)
    node = ZenohTransport.open(router.client_spec(), "node/1", RUN)
    try:
        q = orch.subscribe(K.metrics_expr())
        assert node.wait_matching(K.metrics("node/1"), WAIT)
        node.publish(K.metrics("node/1"), MessageFactory(RUN, "node/1")(Ping, cycle=0, phase="m"))
        assert get(q).msg.src == "node/1"
    finally:
        node.close()
        orch.close()
    assert not router.session.is_closed()


def test_password_authentication() -> None:
    with Router(credentials={"node": "s3cret"}) as r:
        ok = ZenohTransport.open(r.client_spec(user="node", password="s3cret"), "node/1")
        ok.close()
        for spec in (r.client_spec(user="node", password="wrong"), r.client_spec()):
            with pytest.raises(Exception, match="connect"):
                ZenohTransport.open(spec, "node/2")


def test_config_builder_checks_its_input() -> None:
    with pytest.raises(ValueError, match="connect"):
        zenoh_config("client")
    with pytest.raises(ValueError, match="mode"):
        zenoh_config("gossip")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="endpoint"):
        zenoh_config("client", connect=["127.0.0.1:7447"])
    with pytest.raises(ValueError, match="both"):
        zenoh_config("client", connect=["tcp/127.0.0.1:1"], user="u")
    conf = zenoh_config("client", connect=["tcp/127.0.0.1:1"], lease_ms=2000)
    assert '"enabled":false' in conf.get_json("scouting/multicast").replace(" ", "")
    spec = SessionSpec(connect=("tcp/127.0.0.1:1",), user="u", password="hunter2")
    assert SessionSpec.from_dict(spec.to_dict()) == spec
    assert "hunter2" not in repr(spec)
    with pytest.raises(ValueError, match="unknown"):
        SessionSpec.from_dict({"mode": "client", "bogus": 1})


_THREADS = """
import json, os, sys
from netguide.runtime.session import SessionSpec
s = SessionSpec.from_dict(json.loads(sys.argv[1])).open()
names = [open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task")]
print(json.dumps(sorted(n for n in names if n != "python" and not n.startswith("python"))))
s.close()
"""


def _zenoh_threads(spec: SessionSpec, env: dict[str, str]) -> list[str]:
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", _THREADS, json.dumps(spec.to_dict())],
        env=env,
        capture_output=True,
        text=True,
        timeout=WAIT * 3,
        check=True,
    )
    return [n.split("-")[0] for n in json.loads(out.stdout.strip().splitlines()[-1])]


def test_a_client_runs_zenoh_on_one_worker_thread_unless_told_otherwise(router: Router) -> None:
    """runtime.md "Zenoh settings": a client's runtimes are handed over to one worker thread
    (Zenoh's default starts app, acc, tx, net and rx threads; the app runtime may add a
    blocking thread of its own); a ``ZENOH_RUNTIME`` of the
    user's is kept."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
    assert set(_zenoh_threads(router.client_spec(), env)) == {"app"}
    mine = "(app: (worker_threads: 1))"  # the others keep their own threads
    theirs = _zenoh_threads(router.client_spec(), {**env, "ZENOH_RUNTIME": mine})
    assert set(theirs) - {"app"}  # tx, net, ... in threads of their own
