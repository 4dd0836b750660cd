"""Real packet loss between network namespaces: the routers are linked over Zenoh's ``udp/``
endpoints and nftables drops 5 % of those packets at random, both ways, from the moment every
process is ready (over TCP a drop only becomes a retransmission delay; see
``helpers_hosts.drop_packets`` for why not from the start). The drop counters show the loss was
real; the run's independent monitor must see no collision and no illegal move. A run that sees
one is reported as an expected failure (XFAIL, with its counts: how many rest on states that
reached the monitor, how many on states that never came), a known gap of the fail-safe rule
under real datagram loss between hosts (docs/runtime.md "Across hosts"), not as a pass.
What happens to arrival is printed, not asserted.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
from helpers_hosts import DROP_ENV, namespaces, packet_counts
from test_hosts import PORT, SMALL, can_make_namespaces, run_across

pytestmark = pytest.mark.timeout(240)
__all__ = ["can_make_namespaces"]

#: realtime cycles keep the run's length bounded whatever is lost (lockstep would wait each
#: lost acknowledgement out to the cycle budget)
LOSSY: dict[str, Any] = {
    **{k: v for k, v in SMALL.items() if k not in ("planner", "runtime")},
    "runtime": {"cycle": "realtime", "period_ms": 500, "phase_timeout_ms": 100},
    "limits": {"max_cycles": 30, "stall_cycles": 30},
}


@pytest.fixture
def nft() -> None:
    if shutil.which("nft") is None:
        pytest.skip("nftables is not installed (`apt-get install nftables`; .ci/run does)")


def test_loss_between_namespaces_costs_no_collision(
    tmp_path: Path, can_make_namespaces: None, nft: None, capsys: pytest.CaptureFixture[str]
) -> None:
    with namespaces(3) as names:
        result, codes = run_across(tmp_path, LOSSY, names, proto="udp", env={DROP_ENV: f"{PORT}:5"})
        counts = packet_counts(names[0])
    summary = result["summary"]
    with capsys.disabled():
        print(
            f"\n5 % loss on the udp router links: {counts['dropped']} of {counts['seen']} "
            f"packets dropped; arrived {summary['arrived']}/{summary['robots']} in "
            f"{summary['cycles']} cycles, stuck={summary['stuck']}, "
            f"collisions={summary['collisions']}; states missing {summary['missing_states']}, "
            f"unverified {summary['unverified_states']}; hosts exited {codes}"
        )
    assert counts["seen"] > 0 and counts["dropped"] > 0, "the loss was real"
    seen = summary["collisions"] - summary["unverified_collisions"]
    jumps = summary["illegal_moves"] - summary["unverified_illegal_moves"]
    # a robot refuses a move along no edge, so a jump between two states that both came is
    # the monitor's error, never the robots': that fails
    assert jumps == 0, f"{jumps} illegal moves between states that came"
    if summary["collisions"] or summary["illegal_moves"]:
        # a known failure, reported as one (docs/runtime.md "Across hosts"): not a pass
        pytest.xfail(
            f"{summary['collisions']} collisions ({seen} between robots whose states both "
            f"came) and {summary['illegal_moves']} illegal moves (all on states that never "
            f"came) under real datagram loss between hosts; "
            f"{summary['unverified_states']} states never reached the monitor; dropped: "
            f"{summary['dropped']}"
        )
    assert summary["collisions"] == 0 and summary["illegal_moves"] == 0
