"""The oracle itself must catch what it is meant to catch."""

from netguide.launch.validate import validate_plan

LINE = [(0, 1), (1, 2), (2, 3)]


def test_clean_plan_passes():
    frames = [{0: 0, 1: 3}, {0: 1, 1: 2}, {0: 1, 1: 2}]
    assert validate_plan(LINE, False, frames).ok


def test_vertex_conflict():
    frames = [{0: 0, 1: 2}, {0: 1, 1: 1}]
    chk = validate_plan(LINE, False, frames)
    assert chk.vertex_conflicts == [(1, 0, 1, 1)]
    assert chk.collisions == 1


def test_swap_conflict():
    frames = [{0: 1, 1: 2}, {0: 2, 1: 1}]
    chk = validate_plan(LINE, False, frames)
    assert len(chk.swap_conflicts) == 1 and not chk.ok


def test_following_is_not_a_swap():
    frames = [{0: 1, 1: 2}, {0: 2, 1: 3}]
    assert validate_plan(LINE, False, frames).ok


def test_jump_and_direction():
    assert validate_plan(LINE, False, [{0: 0}, {0: 2}]).illegal_moves
    assert validate_plan(LINE, True, [{0: 1}, {0: 0}]).illegal_moves
    assert validate_plan(LINE, True, [{0: 0}, {0: 1}]).ok


def test_entry_and_exit_rules():
    starts, goals = {0: 0}, {0: 3}
    assert validate_plan(
        LINE, False, [{0: None}, {0: 1}], starts=starts, goals=goals
    ).illegal_appearances
    assert validate_plan(
        LINE, False, [{0: 2}, {0: None}], starts=starts, goals=goals
    ).illegal_appearances
    back = [{0: 3}, {0: None}, {0: 0}]
    assert validate_plan(LINE, False, back, starts={0: 3}, goals=goals).illegal_appearances
    assert validate_plan(LINE, False, [{0: None}, {0: 0}, {0: 1}], starts=starts, goals=goals).ok
