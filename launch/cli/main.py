"""The ``netguide`` command line.

Each command group lives in its own module with a ``register(subparsers)`` function that adds
its parser and sets ``func`` (a callable taking the parsed namespace and returning an exit
status). Bad input raises :class:`~netguide.launch.errors.InputError`, printed here as one line
with exit status 2; a failed run raises :class:`~netguide.launch.errors.RunFailed` (status 1).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import shlex
import sys
from collections.abc import Sequence

from netguide.launch.errors import InputError, RunFailed

#: command -> (module with ``register(subparsers)``, one-line help): the registry of the
#: command modules, imported by name. Only the module of the command being run is imported, so
#: start-up stays fast; the others get a stub parser for ``netguide --help``. Every module named
#: here is in ``netguide.launch.cli``, so the import-linter contracts (pyproject.toml) still see
#: every edge between layers: those are explicit imports in the command modules.
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("netguide.launch.cli.run", "launch a deployment as real OS processes over Zenoh"),
    "simulate": ("netguide.launch.cli.run", "run a mission in one process, deterministically"),
    "stp": ("netguide.launch.cli.area", "area patrol: spanning-tree patrol cycles and simulation"),
    "fop": ("netguide.launch.cli.fence", "fence patrol: FOP predictions and the overlap optimiser"),
    "bench": ("netguide.launch.cli.bench", "benchmark and profiling suites"),
    "host": (
        "netguide.launch.cli.host",
        "serve one host of a deployment across hosts: its router and fork server",
    ),
    "profile": (
        "netguide.launch.cli.profile",
        "where a run's cycles spent their time: per phase, per node, the critical path",
    ),
}


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"netguide: error: {message}\n")


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    parser = _Parser(
        prog="netguide",
        description="A sensor network that guides a fleet of robots: network-guided path "
        "planning, area patrol and fence patrol, as real processes over Zenoh.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    words = [a for a in (argv if argv is not None else sys.argv[1:]) if not a.startswith("-")]
    chosen = COMMANDS[words[0]][0] if words and words[0] in COMMANDS else None
    if chosen is not None:
        importlib.import_module(chosen).register(sub)
    for name, (module, text) in COMMANDS.items():
        if module != chosen:
            sub.add_parser(name, help=text, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    words = list(argv if argv is not None else sys.argv[1:])
    #: the command as typed, for the headers of what it writes (a bench page)
    args.command_line = " ".join(["netguide", *(shlex.quote(str(w)) for w in words)])
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        return int(func(args))
    except InputError as err:
        print(f"netguide: error: {err}", file=sys.stderr)
        return 2
    except RunFailed as err:
        print(f"netguide: run failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("netguide: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
