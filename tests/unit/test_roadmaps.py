"""Generators, loaders and their errors."""

import json
from pathlib import Path

import networkx as nx
import pytest

from netguide.launch.cli.main import main
from netguide.launch.errors import InputError
from netguide.launch.roadmaps import (
    dense_grid,
    load_graph,
    load_map,
    sparse_random,
    sparse_urban,
)
from netguide.launch.scenarios import build_problem, sides
from tests.helpers_nav import config

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


def test_dense_grid_is_the_seed_size():
    rm = dense_grid(1)
    assert rm.n == 329
    assert 960 <= rm.n_edges <= 1060
    assert not rm.directed and rm.is_strongly_connected()


def test_sparse_random_is_the_seed_size_and_2_connected():
    rm = sparse_random(1)
    assert (rm.n, rm.n_edges) == (217, 442)
    g = nx.Graph(rm.edges())
    assert nx.is_biconnected(g)


def test_sparse_urban_is_one_way_and_strongly_connected():
    for seed in (1, 2):
        rm = sparse_urban(seed)
        assert rm.directed and rm.is_strongly_connected()
        assert 100 <= rm.n <= 120
        assert all(not rm.has_edge(v, u) for u, v in rm.edges())


def test_generators_are_seeded():
    assert dense_grid(3).edges() == dense_grid(3).edges()
    assert dense_grid(3).edges() != dense_grid(4).edges()


def test_movingai_map_and_scen(tmp_path):
    m = tmp_path / "t.map"
    m.write_text("type octile\nheight 3\nwidth 4\nmap\n..@.\n....\n@...\n")
    rm, gm = load_map(m)
    assert rm.n == 10 and gm.vertex_of[(0, 0)] == 0
    # 4-connected: (0,0)-(1,0) and (0,0)-(0,1)
    assert rm.has_edge(gm.vertex_of[(0, 0)], gm.vertex_of[(1, 0)])
    assert not rm.has_edge(gm.vertex_of[(0, 0)], gm.vertex_of[(1, 1)])
    s = tmp_path / "t.scen"
    s.write_text("version 1\n0\tt.map\t4\t3\t0\t0\t3\t2\t5\n0\tt.map\t4\t3\t3\t0\t1\t2\t3\n")
    cfg = config(roadmap={"file": str(m), "generator": None}, robots={"count": 2, "scen": str(s)})
    pr = build_problem(cfg)
    assert pr.starts == (gm.vertex_of[(0, 0)], gm.vertex_of[(3, 0)])
    assert not pr.queue


def test_scen_on_obstacle_is_an_error(tmp_path):
    m = tmp_path / "t.map"
    m.write_text("type octile\nheight 2\nwidth 2\nmap\n.@\n..\n")
    s = tmp_path / "t.scen"
    s.write_text("version 1\n0\tt.map\t2\t2\t1\t0\t0\t1\t1\n")
    cfg = config(roadmap={"file": str(m), "generator": None}, robots={"count": 1, "scen": str(s)})
    with pytest.raises(InputError, match="obstacle"):
        build_problem(cfg)


def test_node_link_and_graphml_round_trip(tmp_path):
    rm = sparse_urban(2)
    p = tmp_path / "r.json"
    p.write_text(json.dumps(rm.to_node_link()))
    back, _ = load_graph(p)
    assert back.edges() == rm.edges() and back.directed
    g = nx.DiGraph()
    for v in range(rm.n):
        g.add_node(v, x=float(rm.xy[v, 0]), y=float(rm.xy[v, 1]))
    g.add_edges_from(rm.edges())
    q = tmp_path / "r.graphml"
    nx.write_graphml(g, q)
    back2, _ = load_graph(q)
    assert back2.n == rm.n and back2.n_edges == rm.n_edges


def test_disconnected_roadmap_is_an_error(tmp_path, capsys):
    p = tmp_path / "r.json"
    g = {
        "directed": False,
        "nodes": [{"id": i, "x": i, "y": 0} for i in range(4)],
        "edges": [{"source": 0, "target": 1}, {"source": 2, "target": 3}],
    }
    p.write_text(json.dumps(g))
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        f"roadmap: {{file: {p}}}\nsensors: {{count: 1}}\nrobots: {{count: 1, scenario: random}}\n"
    )
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not connected" in err[0]


def test_duplicate_starts_are_an_error(tmp_path):
    a = tmp_path / "a.json"
    a.write_text(json.dumps({"agents": [{"start": 0, "goal": 5}, {"start": 0, "goal": 6}]}))
    cfg = config(robots={"count": 2, "agents": str(a), "scenario": "random"})
    with pytest.raises(InputError, match="share the start"):
        build_problem(cfg)


def test_unreachable_goal_is_an_error(tmp_path):
    rm = sparse_urban(2)
    data = rm.to_node_link()
    # cut the one-way ring: drop every edge into vertex 0
    data["edges"] = [e for e in data["edges"] if e["target"] != 0]
    p = tmp_path / "r.json"
    p.write_text(json.dumps(data))
    cfg = config(roadmap={"file": str(p), "generator": None})
    with pytest.raises(InputError, match="strongly connected"):
        build_problem(cfg)


def test_boundary_scenario_uses_two_sides():
    cfg = config(roadmap={"generator": "dense-grid"}, robots={"count": 40, "scenario": "boundary"})
    pr = build_problem(cfg)
    sd = sides(pr.roadmap)
    boundary = set().union(*sd.values())
    assert pr.queue
    for s, g in zip(pr.starts, pr.goals, strict=True):
        assert s in boundary and g in boundary
        assert any(s in v and g not in v for v in sd.values())


@pytest.mark.skipif(not (DATA / "movingai").exists(), reason="shared benchmark data not present")
def test_shared_movingai_maps_load():
    rm, gm = load_map(DATA / "movingai" / "maps" / "random-32-32-10.map")
    assert rm.n > 800 and rm.is_strongly_connected()
