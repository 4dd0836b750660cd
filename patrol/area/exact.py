"""Exact minimal directed Hamiltonian cycle over the covered cells (beyond the seed).

The seed's Lemma 1 (every Hamiltonian cycle of the fine grid comes from a spanning tree) does
not hold (area-patrol.md), so the MST only gives the cheapest STC cycle. This module solves the
asymmetric TSP on the grid graph of covered cells exactly with OR-Tools CP-SAT's circuit
constraint (``add_circuit``), the STC cycle given as a solution hint, under a time limit. It
reports the best cycle found, the proven lower bound and the gap.

CP-SAT needs integer costs: each cost is multiplied by ``scale``; a cost that is then not an
integer (to 1e-6) is rounded *down*, so the solver's bound stays a valid lower bound on the
true optimum (the reported length is always recomputed from the true costs).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ortools.sat.python import cp_model

from netguide.patrol.area.blocks import BlockGraph
from netguide.patrol.area.cycle import Cycle, make_cycle, orientation
from netguide.patrol.area.grid import Cell, CostLayers


@dataclass(frozen=True)
class ExactResult:
    cycle: Cycle
    lower_bound: float
    optimal: bool
    wall_s: float
    status: str

    @property
    def gap(self) -> float:
        """Relative gap ``(length − bound) / length`` (0 when proven optimal)."""
        if self.optimal:
            return 0.0
        return max(0.0, (self.cycle.length - self.lower_bound) / self.cycle.length)


def _integer_cost(c: float, scale: int) -> int:
    v = c * scale
    r = round(v)
    return int(r) if abs(v - r) < 1e-6 else math.floor(v)


def exact_cycle(
    graph: BlockGraph,
    costs: CostLayers,
    hint: Cycle | None = None,
    *,
    time_limit: float = 20.0,
    workers: int = 2,
    scale: int = 1000,
    seed: int = 0,
) -> ExactResult:
    """The minimal directed Hamiltonian cycle over ``graph``'s fine cells (or the best found)."""
    cells: list[Cell] = sorted(graph.fine_cells(), key=lambda c: (c[1], c[0]))
    index = {c: i for i, c in enumerate(cells)}
    model = cp_model.CpModel()
    arcs: dict[tuple[int, int], cp_model.IntVar] = {}
    objective = []
    for u in cells:
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            v = (u[0] + dx, u[1] + dy)
            if v in index:
                lit = model.new_bool_var(f"a{index[u]}_{index[v]}")
                arcs[(index[u], index[v])] = lit
                objective.append(_integer_cost(costs.cost(u, v), scale) * lit)
    model.add_circuit([(i, j, lit) for (i, j), lit in arcs.items()])
    model.minimize(sum(objective))
    if hint is not None:
        used = {
            (index[hint.cells[i]], index[hint.cells[(i + 1) % len(hint)]]) for i in range(len(hint))
        }
        for key, lit in arcs.items():
            model.add_hint(lit, key in used)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = float(time_limit)
    solver.parameters.num_workers = int(workers)
    solver.parameters.random_seed = int(seed)
    start = time.perf_counter()
    status = solver.solve(model)
    wall = time.perf_counter() - start
    bound = solver.best_objective_bound / scale if status != cp_model.UNKNOWN else 0.0
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        succ = {i: j for (i, j), lit in arcs.items() if solver.boolean_value(lit)}
        order = [0]
        while len(order) < len(cells):
            order.append(succ[order[-1]])
        tour = [cells[i] for i in order]
        cycle = make_cycle(tour, costs, orientation(tour), "exact")
        if hint is not None and hint.length < cycle.length:
            cycle = make_cycle(list(hint.cells), costs, hint.world, "exact")
    elif hint is not None:
        cycle = make_cycle(list(hint.cells), costs, hint.world, "exact")
    else:
        raise TimeoutError(f"no Hamiltonian cycle found within {time_limit} s")
    optimal = status == cp_model.OPTIMAL
    return ExactResult(cycle, min(bound, cycle.length), optimal, wall, solver.status_name(status))
