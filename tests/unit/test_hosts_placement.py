"""The ``hosts`` section, the placement over hosts and the hosts' access rules (docs/runtime.md,
"Across hosts")."""

from __future__ import annotations

from typing import Any

import networkx as nx
import pytest

from netguide.launch.config.model import dump_config, load_config
from netguide.launch.deploy.placement import bfs_order, place
from netguide.launch.errors import InputError
from netguide.launch.missions.navigate.deploy import spread_over_hosts
from netguide.launch.navigation.simulate import build_network
from netguide.launch.scenarios import build_problem
from netguide.runtime.access import access_rules
from netguide.runtime.hostlink import control_endpoint, host_grant, link_grant
from netguide.runtime.keys import Keys

TWO = [
    {"name": "main", "endpoint": "tcp/10.0.0.1:7447"},
    {"name": "b", "endpoint": "udp/10.0.0.2:7447"},
]


def test_hosts_load_and_the_config_without_them_is_unchanged() -> None:
    cfg = load_config(None, defaults={"hosts": TWO})
    assert [h.name for h in cfg.hosts] == ["main", "b"]
    assert "hosts" in dump_config(cfg)
    assert "hosts" not in dump_config(load_config(None))


@pytest.mark.parametrize(
    ("hosts", "says"),
    [
        ([TWO[0]], "two hosts or more"),
        ([TWO[0], {**TWO[1], "name": "main"}], "given twice"),
        ([TWO[0], {**TWO[1], "endpoint": TWO[0]["endpoint"]}], "two hosts"),
        ([TWO[0], {**TWO[1], "endpoint": "10.0.0.2:7447"}], "is not tcp/<address>:<port>"),
        ([TWO[0], {**TWO[1], "endpoint": "tcp/10.0.0.2:99999"}], "not in 1-65535"),
        ([TWO[0], {**TWO[1], "name": "B b"}], "lower-case letters"),
        ([TWO[0], {"name": "b"}], "Field required"),
    ],
)
def test_a_bad_hosts_section_is_one_line_naming_it(hosts: list[dict[str, Any]], says: str) -> None:
    with pytest.raises(InputError) as err:
        load_config(None, defaults={"hosts": hosts})
    text = str(err.value)
    assert "field 'hosts" in text and says in text and "\n" not in text


def test_each_host_holds_connected_regions_and_its_nodes_robots() -> None:
    cfg = load_config(None, defaults={"sensors": {"count": 16}, "robots": {"count": 30}})
    problem = build_problem(cfg, None)
    net = build_network(cfg, problem)
    robots_of: dict[int, list[int]] = {n: [] for n in range(net.m)}
    for r, start in enumerate(problem.starts):
        robots_of[int(net.owner[start])].append(r)
    where = place(net.neighbours, robots_of, ["a", "b", "c"])
    graph = nx.Graph([(n, m) for n in range(net.m) for m in net.neighbours[n]])
    sizes = []
    for host in "abc":
        nodes = [
            int(p.split("/")[1]) for p, h in where.items() if h == host and p.startswith("node/")
        ]
        sizes.append(len(nodes))
        assert nx.is_connected(graph.subgraph(nodes)), f"host {host}'s regions are contiguous"
    assert sorted(sizes) == [5, 5, 6]
    for n, robots in robots_of.items():
        assert all(where[f"robot/{r}"] == where[f"node/{n}"] for r in robots)
    assert sorted(bfs_order([[1], [0], [3], [2]])) == [0, 1, 2, 3]


def test_a_host_may_write_only_its_own_processes_keys() -> None:
    keys = Keys("run1")
    procs = ["node/0", "node/1", "robot/0", "robot/1"]
    acl = host_grant(access_rules(keys, procs), keys, {"b": ["node/1", "robot/1"]})
    rules = {r["id"]: r for r in acl["rules"]}
    puts = rules["host-b-puts"]["key_exprs"]
    assert set(keys.writes("node/1")) | set(keys.writes("robot/1")) <= set(puts)
    assert not set(keys.writes("node/0")) & set(puts)
    assert rules["host-b-puts"]["flows"] == ["ingress"]
    assert {"id": "host-b", "usernames": ["host.b"]} in acl["subjects"]
    linked = link_grant(access_rules(keys, ["robot/1"]), keys, "abc123")
    assert {"id": "link", "zids": ["abc123"]} in linked["subjects"]
    assert control_endpoint("udp/10.0.0.1:7447") == "tcp/10.0.0.1:7447"
    assert control_endpoint("tcp/10.0.0.1:7447") == "tcp/10.0.0.1:7447"


@pytest.mark.parametrize(
    ("over", "says"),
    [
        ({"security": {"auth": False, "acl": False}}, "needs security.auth and security.acl"),
        ({"security": {"tls": True}}, "security.tls"),
        ({}, "NETGUIDE_HOST_SECRET"),
    ],
)
def test_a_run_across_hosts_needs_credentials(
    over: dict[str, Any], says: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("NETGUIDE_HOST_SECRET", raising=False)
    cfg = load_config(None, defaults={"hosts": TWO, **over})
    with pytest.raises(InputError, match=says):
        spread_over_hosts(None, cfg)  # type: ignore[arg-type]
