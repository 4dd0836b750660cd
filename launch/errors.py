"""Errors that the command line turns into one clear line and exit status 2 (bad input) or 1."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input from the user: a config, map, file, message or argument.

    The message must name what is wrong (file, field and reason) in one line; the CLI prints
    ``netguide: error: <message>`` and exits with status 2, without a traceback.
    """


class RunFailed(RuntimeError):
    """The run itself failed (stuck, a crashed process); the CLI exits with status 1."""
