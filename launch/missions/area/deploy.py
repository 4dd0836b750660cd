"""``mission: area-patrol`` under ``netguide run``: the patrol as real processes over Zenoh
(docs/area-patrol.md, "In the runtime").

One deployment, two stages, the same processes throughout: the **transit**, a navigation run
(``<out>/transit/``) that guides every robot to its start point, then, after ``ctl/stop``, the
**patrol** (:mod:`netguide.nodes.area_shell`, :mod:`netguide.robots.area.shell`), in which the
orchestrator announces the starts (``PatrolStart``), ticks patrol cycles (``PatrolTick``) and
kills the robots of ``area_patrol.losses``. Its monitor records the robots' own ``PatrolState``
telemetry: the figures come from those measured visits, and ``collisions`` checks their paths.
Link faults apply to the node links ("A flood that survives loss"), robot kills are losses,
node kills and pauses put the node out, its cells adopted ("Node faults").
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from netguide.launch.config.area import AreaPatrolConfig
from netguide.launch.config.model import Config
from netguide.launch.errors import InputError, RunFailed
from netguide.launch.missions.area.faults import PatrolFaults, flood_figures, patrol_faults
from netguide.launch.missions.area.measured import measured_result
from netguide.launch.missions.area.node_faults import NodeFaults
from netguide.launch.missions.area.outages import (
    Outages,
    event_lateness,
    merge_reports,
)
from netguide.launch.missions.area.plan import Setup, prepare
from netguide.launch.missions.area.simulate import SECTION, area_config, roadmap_of, write_area_run
from netguide.launch.missions.area.summary import summary_of
from netguide.launch.navigation.deploy import PRELOAD
from netguide.launch.navigation.outputs import write_navigation
from netguide.launch.navigation.simulate import NavResult, build_network
from netguide.launch.progress import cycle_text, reporter
from netguide.nodes.area_shell import AREA_KEY, AreaWorld, to_disturbance
from netguide.nodes.network import SensorNetwork
from netguide.nodes.problem import Problem
from netguide.nodes.roadmap import Roadmap
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import Cell
from netguide.patrol.area.initialization import initialize
from netguide.patrol.area.simulate import Schedule
from netguide.patrol.area.timeline import EPS
from netguide.runtime.access import Security
from netguide.runtime.faults import FaultSpec, parse_faults
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.area import (
    PatrolMetrics,
    PatrolReady,
    PatrolStart,
    PatrolState,
)
from netguide.runtime.wire.messages import Stop

log = logging.getLogger(__name__)


def _roadmap(setup: Setup) -> tuple[Roadmap, dict[Cell, int], tuple[Cell, ...]]:
    data, ids = roadmap_of(setup.plan)
    cells = tuple(FineGraph(setup.plan.grid, setup.plan.costs).cells)
    xy = [(float(n["x"]), float(n["y"])) for n in data["nodes"]]
    edges = [(int(e["source"]), int(e["target"])) for e in data["edges"]]
    rm = Roadmap.from_edges(xy, edges, directed=bool(data["directed"]), name="area-patrol")
    return rm, ids, cells


class AreaDeployment(NodeFaults):
    """The two-stage deployment of the module docstring."""

    node_target = "netguide.nodes.area_shell:main"
    robot_target = "netguide.robots.area.shell:main"
    verbs = ("tick", "start", "stop", "patrol", "end")
    # the navigation halves stop on ctl/stop, the patrol halves on ctl/end
    stop_verbs = ("stop", "end")
    preload = (*PRELOAD, "netguide.nodes.area_shell", "netguide.robots.area.shell")
    # link faults reach the patrol's node links only (docs/area-patrol.md): the transit and
    # the orchestrator's control are not retried in this mission
    faulty_control = False

    def __init__(
        self,
        cfg: Config,
        nav_cfg: Config,
        *,
        sim: AreaPatrolConfig,
        setup: Setup,
        area: AreaWorld,
        problem: Problem,
        network: SensorNetwork,
        faults: list[FaultSpec],
        out: Path,
    ) -> None:
        super().__init__(
            nav_cfg, problem, network=network, faults=faults, out=out / "transit", logs=out / "logs"
        )
        self.area_cfg = cfg
        self.security = Security(**cfg.security.model_dump())
        self.sim = sim
        self.setup = setup
        self.area = area
        self.root = out
        self.ready_from: set[str] = set()
        self.patrol_metrics: dict[int, dict[str, PatrolMetrics]] = {}
        self.patrol_acks: dict[int, set[int]] = {}
        self.measured: dict[int, list[tuple[float, int]]] = {}
        self.refused: dict[int, int] = {}
        self.killed: dict[int, float] = {}
        self.detections: list[dict[str, Any]] = []
        self.node_counts: Counter[str] = Counter()
        self.tick_ms: list[float] = []
        self.patrol_failure: str | None = None
        self.ready: list[float] = []
        self.replica: Schedule | None = None
        self.ticks = 0
        self.patrol_s = 0.0
        #: (patrol cycle, robot): kill faults of the config
        self.kill_at: list[tuple[int, int]] = []
        #: the link faults every node applies to what it sends its neighbours in the patrol
        self.link_faults: list[dict[str, Any]] = []
        #: the patrol time of each patrol cycle's tick
        self.tick_times: list[float] = []
        #: (node, origin, order, cycle detected, cycle learned) of every flood learned
        self.learned: list[tuple[str, int, int, int, int]] = []
        #: kill and pause faults on nodes (patrol cycles), the nodes out, the ticks' wall
        #: times and when each detection's report came
        self.node_faults: list[FaultSpec] = []
        self.nodes_out = Outages()
        self.tick_walls: list[float] = []
        self.detect_walls: dict[int, float] = {}
        self.states_seen: set[tuple[int, int]] = set()
        self.report_rounds: Counter[tuple[int, str]] = Counter()
        self.known = []
        self.patrol_only = False

    def shares(self) -> dict[str, Any]:
        return {**super().shares(), AREA_KEY: self.area}

    def node_cfg(self, n: int, initial: list[int] | None) -> dict[str, Any]:
        c = super().node_cfg(n, initial)
        c["patrol_faults"] = list(self.link_faults)
        return c

    # -- messages --------------------------------------------------------------------------

    def handle(self, item: Any) -> None:
        if isinstance(item, Delivery):
            msg = item.msg
            if isinstance(msg, PatrolReady):
                self.inbox.received[msg.kind] += 1
                self.ready_from.add(msg.src)
                return
            if isinstance(msg, PatrolMetrics):
                self.inbox.received[msg.kind] += 1
                self._metrics(msg)
                return
            if isinstance(msg, PatrolState):
                self.inbox.received[msg.kind] += 1
                self.patrol_acks.setdefault(msg.cycle, set()).add(msg.robot)
                if (msg.robot, msg.cycle) not in self.states_seen:  # a copy adds no visit
                    self.states_seen.add((msg.robot, msg.cycle))
                    self.measured.setdefault(msg.robot, []).extend(msg.arrivals())
                self.refused[msg.robot] = msg.refused
                return
        super().handle(item)

    def _metrics(self, msg: PatrolMetrics) -> None:
        mine = self.patrol_metrics.setdefault(msg.cycle, {})
        mine[msg.src] = merge_reports(mine.get(msg.src), msg)
        self.report_rounds[(msg.cycle, msg.src)] += 1

    # -- the patrol ------------------------------------------------------------------------

    def _ready_times(self) -> list[float]:
        frames = self.monitor.frames
        out = []
        for r, goal in enumerate(self.problem.goals):
            f = len(frames) - 1
            if frames[f].get(r) != goal:
                self.fail(f"robot {r} is not on its start point after the transit")
            while f > 0 and frames[f - 1].get(r) == goal:
                f -= 1
            out.append(float(f))
        return out

    def _kill(self, robot: int, now: float) -> None:
        if self.end_process(f"robot/{robot}"):
            self.killed[robot] = now

    def _patrol(self) -> None:
        k = len(self.problem.starts)
        area = self.area
        self.ready = self._ready_times()
        orch, keys = self.orch, self.keys
        names = set(self.nodes) | set(self.robots)
        orch.publish(keys.ctl("stop"), self.make(Stop, cycle=0, phase="ctl", reason="patrol"))
        self.wait_for(lambda: names <= self.ready_from, "every process's patrol readiness", 60.0)
        orch.publish(
            keys.ctl("patrol"), self.make(PatrolStart, cycle=0, phase="ctl", ready=self.ready)
        )
        transit = [[(self.ready[r], area.init.start_of(r).cell)] for r in range(k)]
        replica = Schedule(area.grid, area.costs, area.cycle, area.init, transit=transit)
        self.replica = replica
        t0 = replica.t0
        kills = sorted((t0 + x.time, x.robot) for x in self.setup.losses)
        now = max(self.ready)
        end_time = replica.end_time(area.laps)
        limit = int(4 * (end_time - now) / area.tick) + 10_000
        for n in range(limit):
            while kills and kills[0][0] <= now + EPS:
                self._kill(kills.pop(0)[1], now)
            for _, r in [x for x in self.kill_at if x[0] == n]:
                self._kill(r, now)
            self.node_faults_at(n, t0 + self.tick_times[-1] if self.tick_times else now)
            replica.advance(now)
            self.tick_times.append(now - t0)
            began = time.perf_counter()
            self.tick_walls.append(began)
            want = {r for r in range(k) if replica.working(r) and r not in self.killed}

            self.answers(n, now, want)
            self.tick_ms.append(1000.0 * (time.perf_counter() - began))
            self.patrol_acks.pop(n, None)
            got = self.patrol_metrics.pop(n, {})
            nxt = now + area.tick
            for src in sorted(got):
                m = got[src]
                for d in m.detected:
                    if d.order in self.detect_walls:  # one detection, however many reports
                        continue
                    self.detect_walls[d.order] = time.perf_counter()
                    self.known.append(d)
                    replica.offer(to_disturbance(d), d.order)
                    self.detections.append(
                        {"node": src, "cycle": n, "detected_at": now, **d.model_dump(mode="json")}
                    )
                if m.next_time is not None:
                    nxt = min(nxt, m.next_time)
                end_time = max(end_time, m.end_time)
            for m in got.values():
                for c, v in m.counts.items():
                    self.node_counts[f"{m.src}:{c}"] = v
                self.learned += [(m.src, x[0], x[1], x[2], x[3]) for x in m.learned]
            self.ticks = n + 1
            reporter().step(
                cycle_text(
                    n + 1,
                    None,
                    patrol_time=f"{now - t0:.0f}/{end_time - t0:.0f}",
                    robots=f"{len(want)} patrolling",
                    detections=str(len(self.known)),
                )
            )
            if kills:  # a loss still to come: the run lasts until laps cycles after it
                end_time = max(end_time, kills[-1][0] + area.laps * area.cycle.length)
                nxt = min(nxt, kills[0][0])
            if now >= end_time - EPS:
                break
            now = max(min(nxt, end_time), now + EPS)
        else:
            self.fail(f"the patrol did not end within {limit} cycles")

    # -- the whole run ---------------------------------------------------------------------

    def cycles(self) -> None:
        super().cycles()  # the transit
        if self.stuck:
            self.failure = "the transit to the start points got stuck"
            return
        t1 = time.perf_counter()
        self._patrol()
        self.patrol_s = time.perf_counter() - t1
        self.sample_memory()

    # -- the run directory -----------------------------------------------------------------

    def _write_transit(self) -> dict[str, Any]:
        """The transit's navigation run directory (``<out>/transit/``); its summary."""
        records, stuck, transit_s = self.records, self.stuck, self.loop_s
        mon = self.monitor
        if not mon.frames:
            mon.frames = [{r: None for r in mon.robots}]
        nav = NavResult(
            frames=mon.frames[: len(records) + 1],
            records=records,
            stuck=stuck,
            stuck_robots=mon.unfinished() if stuck else [],
            wall_s=transit_s,
            refused=mon.refused() if mon.last else 0,
        )
        return write_navigation(
            self.cfg,
            self.problem,
            network=self.network,
            result=nav,
            out=self.out,
            processes=self.processes or (2 + len(self.nodes) + len(self.robots)),
            extra={"stage": "transit"},
        )

    def write(self, wall_s: float) -> dict[str, Any]:
        records, transit_s, wall = self.records, self.loop_s, wall_s
        transit = self._write_transit()
        processes = self.processes or (2 + len(self.nodes) + len(self.robots))
        if self.replica is None or self.ticks == 0:
            reason = self.failure or "the patrol never started"
            failed = {"mission": "area-patrol", "stuck": True, "failed": True, "failure": reason}
            (self.root / "summary.json").write_text(json.dumps(failed, indent=2) + "\n")
            raise RunFailed(f"{reason} (run directory {self.root})")
        result, deviations = measured_result(
            self.area,
            self.replica,
            ready=self.ready,
            measured=self.measured,
            killed=self.killed,
            robots=len(self.problem.starts),
        )
        summary = summary_of(result, self.setup.plan, wall)
        ms = np.asarray(self.tick_ms) if self.tick_ms else np.zeros(1)
        floods = sum(v for key, v in self.node_counts.items() if key.endswith(":disturbances"))
        summary.update(
            processes=processes,
            stuck=self.failure is not None,
            runtime={
                "run_id": self.run_id,
                "nodes": len(self.nodes),
                "robots": len(self.robots),
                "startup_s": self.startup_s,
                "transit_cycles": len(records),
                "transit_wall_s": transit_s,
                "transit_collisions": transit.get("collisions"),
                "transit_planning_ms": transit.get("planning_ms"),
                "patrol_cycles": self.ticks,
                "patrol_wall_s": self.patrol_s,
                "patrol_cycle_ms": {
                    "p50": float(np.percentile(ms, 50)),
                    "p95": float(np.percentile(ms, 95)),
                    "max": float(ms.max()),
                },
                "received_by_orchestrator": dict(self.inbox.received),
                "detections": self.detections,
                "disturbances_known_by_nodes": floods,
                "killed": {str(r): t for r, t in self.killed.items()},
                "refused_moves": sum(self.refused.values()),
                "plan_deviations": deviations,
                "flood": flood_figures(self.node_counts, self.learned, self.tick_times),
                "node_outages": self.nodes_out.records,
                "event_lateness": event_lateness(
                    self.detections,
                    self.tick_times,
                    self.tick_walls,
                    walls=self.detect_walls,
                    t0=self.replica.t0,
                ),
                **self.memory,
            },
        )
        summary["faults"] = dict(self.applied) | summary["runtime"]["flood"]["faults"]
        summary["failures"] = self.nodes_out.records
        if self.failure is not None:
            summary["failed"] = True
            summary["failure"] = self.failure
        write_area_run(
            self.root,
            self.area_cfg,
            self.sim,
            result=result,
            plan=self.setup.plan,
            summary=summary,
            start=time.perf_counter() - wall,  # wall_s: the whole run, writing included
        )
        if self.failure is not None:
            raise RunFailed(f"{self.failure} (run directory {self.root})")
        return summary


def run_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Deploy the area patrol of ``cfg`` as processes and write the run directory ``out``."""
    if cfg.planner.kind != "maxplus":
        raise InputError(
            f"planner.kind: '{cfg.planner.kind}' is a one-process baseline; use netguide simulate"
        )
    where = base or Path.cwd()
    try:
        faults: list[FaultSpec] = parse_faults(cfg.faults)
    except ValueError as err:
        raise InputError(str(err)) from err
    cfg = cfg.model_copy(update={"faults": []})
    sim = area_config(cfg, where)
    setup = prepare(sim, cfg.seed, where, SECTION)
    plan = setup.plan
    graph = FineGraph(plan.grid, plan.costs)
    init = initialize(graph, plan.cycle, list(setup.positions), sim.bw)
    roadmap, ids, cells = _roadmap(setup)
    k = len(setup.positions)
    goals = tuple(ids[init.start_of(r).cell] for r in range(k))
    problem = Problem(
        roadmap,
        tuple(ids[p] for p in setup.positions),
        goals,
        queue=False,
        on_arrival="stay",
    )
    nav_cfg = cfg.model_copy(
        update={
            "mission": "navigate",
            "robots": cfg.robots.model_copy(update={"count": k, "on_arrival": "stay"}),
        }
    )
    network = build_network(nav_cfg, problem)
    chosen: PatrolFaults = patrol_faults(faults, nodes=network.m, robots=len(setup.positions))
    events = len(setup.events)
    loss_order: dict[int, int] = {}
    for i, x in enumerate(setup.losses):
        loss_order.setdefault(x.robot, events + i)
    for r in range(k):
        loss_order.setdefault(r, events + len(setup.losses) + r)
    area = AreaWorld(
        plan.grid,
        plan.costs,
        plan.cycle,
        init,
        tuple(setup.events),
        loss_order,
        sim.laps,
        sim.tick,
        cells,
        ids,
    )
    deployment = AreaDeployment(
        cfg,
        nav_cfg,
        sim=sim,
        setup=setup,
        area=area,
        problem=problem,
        network=network,
        faults=[],
        out=out,
    )
    deployment.kill_at = sorted(chosen.kills)
    deployment.node_faults = chosen.nodes
    deployment.link_faults = chosen.links
    return deployment.run()
