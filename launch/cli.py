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
import sys
from collections.abc import Sequence

from netguide.launch.errors import InputError, RunFailed

#: command modules, each with ``register(subparsers)``; imported lazily so ``--help`` is fast
COMMAND_MODULES = (
    "netguide.launch.cli_run",
    "netguide.launch.cli_stp",
    "netguide.launch.cli_fop",
    "netguide.launch.cli_bench",
)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"netguide: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="netguide",
        description="A sensor network that guides a fleet of robots: network-guided path "
        "planning, area patrol and fence patrol, as real processes over Zenoh.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
