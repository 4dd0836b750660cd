"""A robot answers the monitor's query for any cycle of the run, also past its window
(docs/runtime.md "Loss-tolerant control", the monitor): the states the orchestrator asks for
after the last cycle come from the robot's trail, as they were at the time."""

from __future__ import annotations

import queue

import pytest
from helpers_nav import config

from netguide.launch.navigation.simulate import build_network, planner_params
from netguide.launch.scenarios import Problem, build_problem
from netguide.nodes.protocol import Action as PlanAction
from netguide.nodes.wire import action_wire
from netguide.nodes.world import World
from netguide.robots.shell import RobotShell
from netguide.robots.state import RobotState
from netguide.runtime.keys import Keys
from netguide.runtime.transport import Delivery, InMemoryBus
from netguide.runtime.wire.messages import QUERY_WINDOW, MessageFactory, Query, State

pytestmark = pytest.mark.timeout(60)

RUN = "t1"


def _robot() -> tuple[Problem, RobotShell, queue.Queue[Delivery]]:
    """Robot 0 of the helpers' small problem, placed on its start, on an in-memory bus; and
    the queue its states arrive on."""
    cfg = config()
    problem = build_problem(cfg)
    world = World(problem, build_network(cfg, problem), planner_params(cfg))
    state = RobotState(robot=0, start=problem.starts[0], goal=problem.goals[0], on_arrival="stay")
    state.place()
    bus = InMemoryBus()
    shell = RobotShell(0, world, bus.transport("robot/0", RUN), run=RUN, state=state)
    states = bus.transport("orchestrator/0", RUN).subscribe(Keys(RUN).state(0))
    return problem, shell, states


def test_a_query_past_the_window_is_answered_from_the_trail() -> None:
    problem, shell, states = _robot()
    state = shell.state
    rm = problem.roadmap
    start = problem.starts[0]
    path = [start]
    while len(path) < 6:  # a walk along free edges, one move a cycle
        nxt = [w for w in rm.succ[path[-1]] if w not in path]
        assert nxt, "the test roadmap has a walk of five moves from robot 0's start"
        path.append(int(nxt[0]))
    make = MessageFactory(RUN, "node/0")
    cycles = QUERY_WINDOW + 10
    at: dict[int, int | None] = {}
    for c in range(cycles):
        target = path[c + 1] if c + 1 < len(path) else None
        act = PlanAction(0, target, "move" if target is not None else "stay")
        shell.finish(c, action_wire(act, make, c))
        at[c] = state.vertex
    while not states.empty():
        states.get_nowait()
    ask = MessageFactory(RUN, "orchestrator/0")
    for c in (1, 3, cycles - 1):  # 1 and 3 are long out of the window
        shell.on_query(ask(Query, cycle=c, phase="ctl", robots=[0]), realtime=True)
    got = [states.get_nowait().msg for _ in range(states.qsize())]
    assert all(isinstance(m, State) for m in got)
    assert [(m.cycle, m.vertex) for m in got] == [(c, at[c]) for c in (1, 3, cycles - 1)]
    assert at[1] != at[3], "the trail tells the cycles apart (the robot moved between them)"


def test_a_restarted_robot_tells_nothing_of_the_cycles_before_its_restart() -> None:
    """A robot restarted in cycle 5 catches up on the clock from cycle 0 (realtime) where the
    monitor last saw it: what it would say of cycles 0-4 is made up, so it says nothing; of
    cycle 5 on it answers."""
    _problem, shell, states = _robot()
    shell.since = 5
    for c in range(8):
        shell.finish(c, None)
    told = [states.get_nowait().msg.cycle for _ in range(states.qsize())]
    assert told == [5, 6, 7]
    ask = MessageFactory(RUN, "orchestrator/0")
    for c in (2, 6):
        shell.on_query(ask(Query, cycle=c, phase="ctl", robots=[0]), realtime=True)
    assert [states.get_nowait().msg.cycle for _ in range(states.qsize())] == [6]
