"""``mission: fence-patrol`` under ``netguide run``: every robot its own process running FOP
(docs/fence-patrol.md, "In the runtime").

:func:`run_mission` validates the ``fence_patrol:`` section and the faults and draws the motion
noise once (the table ``netguide simulate`` uses, continued for the legs a re-segmentation
adds). :class:`FenceDeployment` forks ``robot/1..r`` (:mod:`netguide.robots.fence.shell`) with
the shared :class:`~netguide.robots.fence.team.FenceTeam`, ticks the cycles (the process faults
of a cycle applied just before its tick), stops once every robot sent its record, and writes
the run directory from the monitor's record (:mod:`netguide.launch.missions.fence.monitor`),
scored by :mod:`netguide.launch.missions.fence.score`.
"""

from __future__ import annotations

import logging
import math
import queue
import time
from collections import Counter
from pathlib import Path
from typing import Any

from netguide.launch.config.fence import BarrierConfig, FencePatrolConfig
from netguide.launch.config.model import Config, dump_config
from netguide.launch.deploy.skeleton import Child, Failed, MissionDeployment
from netguide.launch.deploy.supervisor import ExitEvent
from netguide.launch.errors import InputError, RunFailed
from netguide.launch.missions.fence.monitor import Assembled, Pacer, TeamRecord, epochs_of
from netguide.launch.missions.fence.score import score_epoch
from netguide.launch.missions.fence.simulate import (
    draw_noise,
    fence_config,
    json_safe,
    resolved_config,
    trajectory_json,
    visits_rows,
)
from netguide.launch.output.rundir import RunDir
from netguide.launch.progress import cycle_text, reporter
from netguide.launch.stats import spread
from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.fop import Decision
from netguide.patrol.fence.validate import continuity_problems, overlap_problems
from netguide.robots.fence.team import TEAM_KEY, FenceTeam, noise_columns
from netguide.runtime.access import Security
from netguide.runtime.faults import (
    FaultSpec,
    FlapFault,
    KillFault,
    PauseFault,
    RestartFault,
    parse_faults,
)
from netguide.runtime.keys import KeySchemeError, parse_key
from netguide.runtime.transport import Delivery, LivelinessEvent
from netguide.runtime.wire.fence import FopGate, FopLog, FopTrack
from netguide.runtime.wire.messages import Tick

log = logging.getLogger(__name__)

ROBOT_TARGET = "netguide.robots.fence.shell:main"
PRELOAD = ("netguide.robots.fence.shell", "netguide.patrol.fence.simulate")
#: a run with no new decision, piece or tick for this long is stuck (at least)
STALL_S = 30.0


def build_team(cfg: Config, base: Path | None) -> FenceTeam:
    """The team of ``cfg``: patrol, noise (enough columns for any re-segmentation), cycles."""
    sec, exp = fence_config(cfg, base, deployed=True)
    return _team(sec, exp)


def _team(sec: FencePatrolConfig, exp: fexp.Experiment) -> FenceTeam:
    o = sec.overlap
    patrol = exp.patrol.with_overlap(o)
    cycles = exp.cycles + 1
    noise = draw_noise(exp, o, noise_columns(cycles, patrol.robots))
    barrier = sec.barrier or BarrierConfig()
    return FenceTeam(patrol, noise, cycles, barrier.retry_ms / 1000.0, barrier.timeout_ms / 1000.0)


def _check_faults(faults: list[FaultSpec], robots: int) -> None:
    for i, f in enumerate(faults):
        if isinstance(f, FlapFault):
            raise InputError(
                f"faults[{i}]: flap is not supported by mission fence-patrol (it has no sensor "
                "nodes whose liveliness could flap)"
            )
        if isinstance(f, RestartFault):
            raise InputError(
                f"faults[{i}]: restart is not supported by mission fence-patrol (a robot that "
                "died is off the fence for the rest of the run)"
            )
        if isinstance(f, KillFault | PauseFault):
            role, _, ident = f.target.partition("/")
            if role != "robot" or not ident.isdigit() or not 1 <= int(ident) <= robots:
                raise InputError(
                    f"faults[{i}].target: {f.target!r} is not a robot of this team "
                    f"(robot/1..robot/{robots})"
                )


def run_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Run the fence patrol of ``cfg`` as processes and write the run directory ``out``."""
    sec, exp = fence_config(cfg, base, deployed=True)
    try:
        faults = parse_faults(cfg.faults)
    except ValueError as err:
        raise InputError(str(err)) from err
    team = _team(sec, exp)
    _check_faults(faults, team.patrol.robots)
    return FenceDeployment(cfg, base, sec=sec, exp=exp, team=team, faults=faults, out=out).run()


class FenceDeployment(MissionDeployment):
    """One ``netguide run`` of the fence patrol (see the module docstring)."""

    alive_role = "robot"
    preload = PRELOAD

    def __init__(
        self,
        cfg: Config,
        base: Path | None,
        *,
        sec: FencePatrolConfig,
        exp: fexp.Experiment,
        team: FenceTeam,
        faults: list[FaultSpec],
        out: Path,
    ) -> None:
        super().__init__(faults, out, out / "logs")
        self.cfg, self.base, self.sec, self.exp = cfg, base, sec, exp
        self.security = Security(**cfg.security.model_dump())
        self.team = team
        self.names = [f"robot/{i}" for i in team.team]
        self.record = TeamRecord()
        self.pacer = Pacer(patience=2.0 * team.timeout_s)
        self.alive: set[int] = set()
        self.finished: dict[int, Decision] = {}
        self.exits: list[dict[str, Any]] = []
        self.killed: dict[int, int] = {}
        self.tick_wall: dict[int, float] = {}
        self.received: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.progress = 0.0
        self.patrol_s = 0.0
        self.stall_s = max(STALL_S, 10.0 * team.timeout_s)

    # -- children --------------------------------------------------------------------------
    def robot_cfg(self, robot: int) -> dict[str, Any]:
        return {
            "spec": self.spec,
            "run": self.run_id,
            "id": robot,
            "faults": list(self.cfg.faults),
            "seed": self.cfg.seed,
        }

    def shares(self) -> dict[str, Any]:
        return {TEAM_KEY: self.team}

    def stages(self) -> list[list[Child]]:
        return [[Child(f"robot/{r}", ROBOT_TARGET, self.robot_cfg(r)) for r in self.team.team]]

    def describe(self) -> str:
        return f"{len(self.names)} fence robots"

    def after_ready(self) -> None:
        self.alive = set(self.team.team)

    # -- the queue -------------------------------------------------------------------------
    def _robot_of(self, key: str, src: str, robot: int) -> bool:
        """The telemetry's key and envelope name the robot it is about."""
        try:
            k = parse_key(key)
        except KeySchemeError:
            return False
        named = k.robot if k.kind == "state" else (k.name or "").partition("/")[2]
        return src == f"robot/{robot}" and named == str(robot)

    def handle(self, item: Any) -> None:
        if isinstance(item, Delivery):
            msg = item.msg
            self.received[msg.kind] += 1
            if isinstance(msg, FopTrack | FopGate | FopLog) and not self._robot_of(
                item.key, msg.src, msg.robot
            ):
                self.dropped["spoofed"] += 1
                return
            if isinstance(msg, FopTrack):
                before = len(self.record.pieces.get(msg.robot, {}))
                self.record.take_track(msg)
                if len(self.record.pieces[msg.robot]) > before:
                    self.progress = time.perf_counter()
            elif isinstance(msg, FopGate):
                d = Decision.from_wire(msg.decision)
                if self.pacer.at_gate(msg.robot, d, time.perf_counter()):
                    self._tick(self.pacer.ticked)
            elif isinstance(msg, FopLog):
                self.record.take_log(msg)
                self.progress = time.perf_counter()
                end = self.record.final_decision(msg.robot) if msg.state == "finished" else None
                if end is not None:
                    self.finished[msg.robot] = end
        elif isinstance(item, LivelinessEvent):
            try:
                name = parse_key(item.key).name or ""
            except KeySchemeError:
                return
            role, _, ident = name.partition("/")
            if role == "robot" and ident.isdigit():
                if item.alive:
                    self.alive.add(int(ident))
                else:
                    self.alive.discard(int(ident))
        elif isinstance(item, ExitEvent):
            self.exits.append(
                {"name": item.name, "returncode": item.returncode, "expected": item.expected}
            )
            ident = item.name.partition("/")[2]
            if ident.isdigit():
                self.alive.discard(int(ident))
            if not item.expected and item.returncode != 0:
                self.fail(f"{item.name} (pid {item.pid}) exited with {item.returncode}")

    def drain(self) -> None:
        while True:
            try:
                item = self.q.get_nowait()
            except queue.Empty:
                return
            try:
                self.handle(item)
            except Failed:
                continue

    def closing(self) -> None:
        self.drain()
        self.dropped.update(self.orch.stats.snapshot()["dropped"])

    # -- pacing ----------------------------------------------------------------------------
    def _tick(self, cycle: int) -> None:
        self.orch.publish(self.keys.ctl("tick"), self.make(Tick, cycle=cycle, phase="ctl"))
        if cycle > self.pacer.ticked:
            self.pacer.ticked = cycle
            self.tick_wall[cycle] = time.perf_counter()
            self.progress = time.perf_counter()
            reporter().step(
                cycle_text(cycle + 1, self.team.cycles, robots=f"{len(self.alive)} patrolling")
            )

    def on_killed(self, target: str, cycle: int) -> None:
        robot = int(target.partition("/")[2])
        self.killed[robot] = cycle
        self.alive.discard(robot)

    def _finished(self) -> bool:
        if not self.finished:
            return False
        end = next(iter(self.finished.values()))
        return all(m in self.finished for m in end.members if m in self.alive)

    def _patrol(self) -> float:
        t0 = time.perf_counter()
        self.progress = t0
        while not self._finished():
            c = self.pacer.due(self.alive, time.perf_counter())
            if c is not None:
                self.process_faults(c)
                self._tick(c)
                continue
            if not self.alive:
                self.fail("every robot of the team is gone")
            stuck = self.progress + self.stall_s
            if not self.pump(min(stuck, self.pacer.deadline())) and (time.perf_counter() >= stuck):
                waiting = self.pacer.missing(self.alive)
                self.fail(
                    f"stuck in cycle {self.pacer.ticked + 1}: no progress for "
                    f"{self.stall_s:.0f} s (not at the gate: robots {waiting})"
                )
        # the last cycle ends when the team finishes: no tick follows it
        self.tick_wall.setdefault(self.pacer.ticked + 1, time.perf_counter())
        return time.perf_counter() - t0

    # -- running ---------------------------------------------------------------------------
    def cycles(self) -> None:
        self.patrol_s = self._patrol()
        reporter().done()

    # -- the run directory -----------------------------------------------------------------
    def _runtime(self, run: Assembled, startup_s: float, patrol_s: float) -> dict[str, Any]:
        sent: Counter[str] = Counter()
        retries: Counter[str] = Counter()
        dropped: Counter[str] = Counter(self.dropped)
        faults: Counter[str] = Counter(self.applied)
        latencies: list[float] = []
        conflicts = 0
        for lg in self.record.logs.values():
            sent.update(lg.stats.sent)
            retries.update(lg.stats.retries)
            dropped.update(lg.stats.dropped)
            faults.update(lg.stats.faults)
            latencies.extend(lg.stats.latencies_ms)
            conflicts = max(conflicts, lg.stats.conflicts)
        changes = sum(
            1
            for a, b in zip(run.decisions, run.decisions[1:], strict=False)
            if a.members != b.members
        )
        total = sum(sent.values())
        left = [
            r for r, lg in self.record.logs.items() if lg.state == "left" and r not in self.killed
        ]
        ends: dict[str, str] = {}
        for r in self.team.team:
            record = self.record.logs.get(r)
            ends[f"robot/{r}"] = (
                "killed" if r in self.killed else record.state if record else "no record"
            )
        return {
            "processes": len(self.names) + 2,
            "startup_s": startup_s,
            "patrol_wall_s": patrol_s,
            "messages": dict(sent),
            "messages_total": total,
            "messages_per_s": total / patrol_s if patrol_s > 0 else 0.0,
            "retries": dict(retries),
            "retries_total": sum(retries.values()),
            "barriers": len(run.decisions) - 1,
            "barrier_latency_ms": spread(latencies, empty=None),
            "membership_changes": changes,
            "killed": {f"robot/{r}": c for r, c in sorted(self.killed.items())},
            "left": [f"robot/{r}" for r in sorted(left)],
            "ends": ends,
            "dropped": dict(dropped),
            "faults": dict(faults),
            "conflicting_decisions": max(run.conflicts, conflicts),
            "missing_pieces": sum(run.missing_pieces.values()),
            "received_by_orchestrator": dict(self.received),
            "process_exits": self.exits,
            "runtime": {"run_id": self.run_id, "robots": len(self.names)},
        }

    def write(self, wall_s: float) -> dict[str, Any]:
        patrol = self.team.patrol
        run = self.record.assemble(patrol, self.team.first())
        points = list(self.exp.points)
        noise = self.exp.noise
        noisy = any(v > 0 for v in (noise.speed, noise.delay, noise.turn))
        epochs = [
            score_epoch(
                run,
                e,
                patrol,
                points,
                per_segment=self.exp.per_segment,
                noise=noise if noisy else None,
                seed=self.cfg.seed,
                drawn=self.team.noise,
            )
            for e in epochs_of(run)
        ]
        collisions = overlap_problems(run.trajectory, run.leave)
        illegal = continuity_problems(run.trajectory)
        scored = [e for e in epochs if e["points"]]
        final = scored[-1] if scored else None
        summary: dict[str, Any] = {
            "mission": "fence-patrol",
            "robots": patrol.robots,
            "overlap": patrol.overlap,
            "length": patrol.fence.length,
            "velocity": patrol.fence.speed,
            "turn": patrol.motion.turn,
            "delay": patrol.motion.delay.spec,
            "noise": vars(noise) if noisy else None,
            "cycles": sum(len(e["measured_cycles"]) for e in epochs),
            "cycles_run": len(run.trajectory.releases) - 1,
            "final_robots": len(run.finished.members) if run.finished else None,
        }
        if final is not None:
            summary.update(final.get("measured", {}))
            summary["period"] = final["period"]
            summary["predicted_period"] = final["predicted_period"]
            summary["predicted"] = final["predicted"]
            summary["points"] = final["points"]
        summary.update(
            {
                "epochs": epochs,
                "figures_note": "top-level figures and points are those of the last epoch with "
                "measured cycles (the fleet at the end of the run); 'epochs' has each fleet's, "
                "scored against the exact model of that fleet",
                "collisions": len(collisions),
                "illegal_moves": len(illegal),
                "conflicts": (collisions + illegal)[:20],
                "stuck": self.failure is not None,
                "wall_s": wall_s,
            }
        )
        summary.update(self._runtime(run, self.startup_s, self.patrol_s))
        if self.failure is not None:
            summary["failed"] = True
            summary["failure"] = self.failure
        rd = RunDir(self.out)
        rd.write_text("config.yaml", dump_config(resolved_config(self.cfg, self.sec, self.base)))
        rd.write_csv("visits.csv", visits_rows(run.trajectory, points, run.leave))
        rd.write_csv("metrics.csv", self._cycle_rows(run))
        rd.write_json("trajectory.json", json_safe(_trajectory_json(run)))
        summary = json_safe(summary)
        rd.write_json("summary.json", summary)
        from netguide.launch.output.report import write_report

        write_report(self.out)
        if self.failure is not None:
            raise RunFailed(f"{self.failure} (run directory {self.out})")
        return summary

    def _cycle_rows(self, run: Assembled) -> list[dict[str, Any]]:
        rel = run.trajectory.releases
        sizes = {d.cycle: len(d.layout) for d in run.decisions if d.step == "forward"}
        rows = []
        for c, (a, b) in enumerate(zip(rel, rel[1:], strict=False)):
            t0, t1 = self.tick_wall.get(c), self.tick_wall.get(c + 1)
            rows.append(
                {
                    "cycle": c,
                    "start": round(a, 6),
                    "period": round(b - a, 6),
                    "robots": sizes.get(c),
                    "wall_s": round(t1 - t0, 6) if t0 is not None and t1 is not None else "",
                }
            )
        return rows


def _trajectory_json(run: Assembled) -> dict[str, Any]:
    return {
        **trajectory_json(run.trajectory),
        "leave": {str(r): (x if math.isfinite(x) else None) for r, x in run.leave.items()},
        "decisions": [d.to_wire().model_dump() for d in run.decisions],
    }
