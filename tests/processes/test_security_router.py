"""The router's door and rules (docs/runtime.md, "Security"), on one router and a few client
sessions: no deployment. The rules come from the key scheme (``Keys.writes``), so what holds
here holds in every run: each process puts only on keys that carry its own name, declares
only its own liveliness token, and nobody but the router's own session writes ``ctl/**``.
"""

from __future__ import annotations

import base64
import queue
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from netguide.runtime.access import Gate, Security
from netguide.runtime.keys import Keys
from netguide.runtime.session import SessionSpec
from netguide.runtime.transport import Delivery, LivelinessEvent
from netguide.runtime.wire.messages import Heartbeat, Tick
from netguide.runtime.zenoh_transport import ZenohTransport

PROCS = ["node/0", "node/1", "robot/0", "robot/1"]
WAIT_S = 20.0


def _wait(q: queue.Queue[Delivery], want: str) -> list[str]:
    """Keys taken off ``q`` up to and including ``want`` (bounded wait)."""
    seen: list[str] = []
    end = time.monotonic() + WAIT_S
    while want not in seen:
        left = end - time.monotonic()
        assert left > 0, f"{want} never arrived (got {seen})"
        try:
            seen.append(q.get(timeout=left).key)
        except queue.Empty:
            continue
    return seen


@pytest.fixture(scope="module")
def door() -> Iterator[tuple[Gate, Keys, object]]:
    keys = Keys("sec1")
    gate = Gate(Security(), keys, PROCS)
    with gate.router() as router:
        yield gate, keys, router


def _client(gate: Gate, router: object, proc: str) -> ZenohTransport:
    spec = gate.spec_for(router.client_spec().to_dict(), proc)  # type: ignore[attr-defined]
    return ZenohTransport.open(SessionSpec.from_dict(spec), proc, "sec1")


def test_no_credentials_no_session_and_no_file_left(door: tuple[Gate, Keys, object]) -> None:
    import zenoh

    gate, _, router = door
    anon = router.client_spec()  # type: ignore[attr-defined]
    with pytest.raises(zenoh.ZError):
        anon.open()
    wrong = {**gate.spec_for(anon.to_dict(), "robot/0"), "password": "guess"}
    with pytest.raises(zenoh.ZError):
        SessionSpec.from_dict(wrong).open()
    stranger = {**gate.spec_for(anon.to_dict(), "robot/0"), "user": "robot.9"}
    with pytest.raises(zenoh.ZError):
        SessionSpec.from_dict(stranger).open()
    # the dictionary was read once and removed: no credentials stay on disk
    assert router._tmp is None
    with pytest.raises(ValueError, match="no credentials"):
        gate.spec_for(anon.to_dict(), "robot/9")


def test_each_process_puts_only_in_its_own_name(door: tuple[Gate, Keys, object]) -> None:
    gate, k, router = door
    spy: queue.Queue[Delivery] = queue.Queue()
    orch = ZenohTransport.on_router(router, "orchestrator/0", "sec1")  # type: ignore[arg-type]
    orch.subscribe(k.everything_expr(), spy)
    hb = Heartbeat(run="sec1", cycle=0, phase="x", src="robot/0")
    with _client(gate, router, "robot/0") as bot, _client(gate, router, "node/0") as node:
        denied_bot = [
            k.inbox(1, 0, "info"),  # a node's inbox, as node 0
            k.report(0, 1),  # another robot's report
            k.action(1, 1),  # an action, as the owning node
            k.state(1),
            k.metrics("robot/1"),
            k.ctl("tick"),
        ]
        for key in denied_bot:
            bot.publish(key, hb)
        own_bot = [k.report(0, 0), k.state(0), k.metrics("robot/0"), k.peer(1, 0, "p")]
        for key in own_bot:
            bot.publish(key, hb)
        seen = _wait(spy, own_bot[-1])
        denied_node = [k.inbox(0, 1, "select"), k.action(0, 1), k.ping(1), k.ctl("stop")]
        for key in denied_node:
            node.publish(key, hb)
        own_node = [k.inbox(1, 0, "select"), k.action(0, 0), k.ping(0), k.metrics("node/0")]
        for key in own_node:
            node.publish(key, hb)
        seen += _wait(spy, own_node[-1])
        # the orchestrator (the router's own session) is the only writer of ctl/**
        sub: queue.Queue[Delivery] = bot.subscribe(k.ctl_expr())
        assert bot.wait_matching(k.report(0, 0), WAIT_S)
        orch.publish(k.ctl("tick"), Tick(run="sec1", cycle=1, phase="ctl", src="orchestrator/0"))
        assert _wait(sub, k.ctl("tick")) == [k.ctl("tick")]
    orch.close()
    assert set(own_bot) | set(own_node) <= set(seen)
    assert not (set(denied_bot) | set(denied_node)) & set(seen)


def test_only_its_own_liveliness_token(door: tuple[Gate, Keys, object]) -> None:
    gate, k, router = door
    events: queue.Queue[LivelinessEvent] = queue.Queue()
    orch = ZenohTransport.on_router(router, "orchestrator/0", "sec1")  # type: ignore[arg-type]
    orch.subscribe_liveliness(k.alive_expr(), events, history=False)
    with _client(gate, router, "robot/1") as bot:
        bot.declare_token(k.alive("node", 1))  # someone else's: denied
        bot.declare_token(k.alive("robot", 0))  # someone else's: denied
        bot.declare_token(k.alive("robot", 1))  # its own
        got: list[str] = []
        end = time.monotonic() + WAIT_S
        while k.alive("robot", 1) not in got:
            left = end - time.monotonic()
            assert left > 0, f"its own token never appeared (got {got})"
            try:
                got.append(events.get(timeout=left).key)
            except queue.Empty:
                continue
    orch.close()
    assert got == [k.alive("robot", 1)]


def test_the_router_rules_follow_the_key_scheme() -> None:
    from netguide.runtime.access import access_rules

    rules = access_rules(Keys("r1"), ["node/3", "robot/3"])
    assert rules["default_permission"] == "deny"
    own = {r["id"]: r["key_exprs"] for r in rules["rules"] if r["id"].startswith("own")}
    assert own["own0"] == [
        "ng/r1/metrics/node.3",
        "ng/r1/n/*/from/3/*",
        "ng/r1/n/3/*",
        "ng/r1/r/*/*/3",
    ]
    assert own["own1"] == [
        "ng/r1/metrics/robot.3",
        "ng/r1/n/*/*/3",
        "ng/r1/r/3/*",
        "ng/r1/r/*/from/3/*",
    ]
    assert not any("ctl" in e for exprs in own.values() for e in exprs)


def test_tls_with_a_ca_made_for_the_run() -> None:
    import zenoh

    keys = Keys("sec2")
    gate = Gate(Security(tls=True), keys, ["robot/0"])
    with gate.router() as router:
        assert router.endpoint.startswith("tls/127.0.0.1:")
        spec = router.client_spec()
        untrusting = {**gate.spec_for(spec.to_dict(), "robot/0"), "tls_root_ca": None}
        with pytest.raises(zenoh.ZError):  # a client that does not trust the run's CA
            SessionSpec.from_dict(untrusting).open()
        plain = {
            **gate.spec_for(spec.to_dict(), "robot/0"),
            "connect": [f"tcp/127.0.0.1:{router.port}"],
        }
        with pytest.raises(zenoh.ZError):  # no plain tcp beside it
            SessionSpec.from_dict(plain).open()
        spy: queue.Queue[Delivery] = queue.Queue()
        orch = ZenohTransport.on_router(router, "orchestrator/0", "sec2")
        orch.subscribe(keys.everything_expr(), spy)
        with _client(gate, router, "robot/0") as bot:
            bot.publish(keys.state(0), Heartbeat(run="sec2", cycle=0, phase="x", src="robot/0"))
            assert _wait(spy, keys.state(0)) == [keys.state(0)]
        orch.close()


def test_tls_with_a_ca_given_by_path(tmp_path: Path) -> None:
    import subprocess

    import zenoh

    curve = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    subprocess.run(
        ["openssl", "req", "-x509", *curve, "-keyout", "ca.key", "-out", "ca.pem",
         "-days", "1", "-subj", "/CN=lab-ca"],
        cwd=tmp_path, check=True, capture_output=True,
    )  # fmt: skip
    ca, key = tmp_path / "ca.pem", tmp_path / "ca.key"
    keys = Keys("sec3")
    sec = Security(tls=True, tls_ca=str(ca), tls_ca_key=str(key))
    gate = Gate(sec, keys, ["robot/0"])
    with gate.router() as router:
        spec = gate.spec_for(router.client_spec().to_dict(), "robot/0")
        assert base64.b64decode(spec["tls_root_ca"]) == ca.read_bytes()  # the lab's CA
        SessionSpec.from_dict(spec).open().close()
        untrusting = {**spec, "tls_root_ca": None}
        with pytest.raises(zenoh.ZError):
            SessionSpec.from_dict(untrusting).open()


@pytest.mark.parametrize(
    ("section", "line"),
    [
        ({"tls_ca": "ca.pem"}, "tls_ca and tls_ca_key go together"),
        ({"tls_ca": "ca.pem", "tls_ca_key": "ca.key"}, "tls_ca needs tls: true"),
        ({"tls": True, "tls_ca": "nope.pem", "tls_ca_key": "nope.key"}, "no such file"),
    ],
)
def test_a_bad_ca_is_one_line(tmp_path: Path, section: dict[str, Any], line: str) -> None:
    from netguide.launch.config.model import load_config
    from netguide.launch.errors import InputError

    with pytest.raises(InputError) as err:
        load_config(None, defaults={"security": section})
    assert line in str(err.value) and "\n" not in str(err.value)
