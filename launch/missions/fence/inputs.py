"""The fence patrol's inputs: numbers and deviation functions as the user writes them, and the
experiment config of ``netguide fop experiment``, checked into the model's values
(:mod:`netguide.patrol.fence`). Every problem is one :class:`InputError` line naming the input.
"""

from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path

import yaml
from pydantic import ValidationError

from netguide.launch.config.fence import ExperimentConfig
from netguide.launch.errors import InputError
from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.model import (
    Delay,
    Fence,
    LinearDelay,
    Motion,
    NoDelay,
    Patrol,
    PowerDelay,
    QuadraticDelay,
    TableDelay,
)

DEFAULT_EXPERIMENT = "fop-seed.yaml"


def number(text: str, option: str, *, low: float = 0.0, strict: bool = True) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(value) or value < low or (strict and value == low):
        bound = f"> {low:g}" if strict else f">= {low:g}"
        raise InputError(f"{option}: {text} must be finite and {bound}")
    return value


def integer(text: str, option: str, low: int = 1) -> int:
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"{option}: {text!r} is not an integer") from None
    if value < low:
        raise InputError(f"{option}: {value} must be >= {low}")
    return value


def read_table(path: Path, where: str) -> TableDelay:
    """A ``distance,seconds`` CSV (a header line and ``#`` comments are allowed)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(f"{where}: cannot read {path}: {err.strerror or err}") from None
    rows: list[tuple[float, float]] = []
    header_allowed = True
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in row]
        if not cells or not cells[0] or cells[0].startswith("#"):
            continue
        if len(cells) != 2:
            raise InputError(f"{path}:{number}: expected 'distance,seconds', got {','.join(row)!r}")
        try:
            rows.append((float(cells[0]), float(cells[1])))
        except ValueError:
            if not header_allowed:
                raise InputError(f"{path}:{number}: {','.join(row)!r} is not two numbers") from None
        header_allowed = False
    try:
        return TableDelay(tuple(rows))
    except ValueError as err:
        raise InputError(f"{path}: {err}") from None


def parse_delay(spec: str, option: str = "--delay", base: Path | None = None) -> Delay:
    """``none``, ``linear:A``, ``quadratic:A``, ``power:A:K`` or ``table:FILE.csv``."""
    kind, _, rest = spec.strip().partition(":")
    try:
        if kind == "none" and not rest:
            return NoDelay()
        if kind == "table" and rest:
            path = Path(rest)
            return read_table(path if path.is_absolute() or base is None else base / path, option)
        if kind in ("linear", "quadratic") and rest:
            a = number(rest, option, strict=False)
            return LinearDelay(a) if kind == "linear" else QuadraticDelay(a)
        if kind == "power" and rest.count(":") == 1:
            a_text, k_text = rest.split(":")
            return PowerDelay(number(a_text, option, strict=False), number(k_text, option))
    except ValueError as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"{option}: {err}") from None
    raise InputError(
        f"{option}: {spec!r} is not one of none, linear:A, quadratic:A, power:A:K, table:FILE.csv"
    )


def load_experiment(path: Path | None) -> tuple[ExperimentConfig, str, Path | None]:
    """The config at ``path``, or the packaged default; with its name and folder."""
    if path is None:
        text = (
            resources.files("netguide.launch").joinpath("defaults", DEFAULT_EXPERIMENT).read_text()
        )
        name, base = DEFAULT_EXPERIMENT, None
    else:
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise InputError(f"{path}: cannot read: {err.strerror or err}") from None
        name, base = str(path), path.parent
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise InputError(f"{name}: not valid YAML: {str(err).splitlines()[0]}") from None
    try:
        return ExperimentConfig.model_validate(raw), name, base
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "(top level)"
        raise InputError(f"{name}: {where}: {first['msg']}") from None


def build_experiment(
    cfg: ExperimentConfig, name: str, base: Path | None, delay: str | None
) -> fexp.Experiment:
    if delay is not None:
        d = parse_delay(delay)
    elif isinstance(cfg.delay, str):
        d = parse_delay(cfg.delay, f"{name}: delay", base)
    else:
        try:
            d = TableDelay(tuple(cfg.delay))
        except ValueError as err:
            raise InputError(f"{name}: delay: {err}") from None
    try:
        patrol = Patrol(Fence(cfg.length, cfg.velocity), cfg.robots, 1, Motion(cfg.turn, d))
        for at in cfg.points:
            patrol.locate(at)
        noise = fexp.Noise(cfg.noise.speed, cfg.noise.delay, cfg.noise.turn)
        return fexp.Experiment(
            patrol,
            tuple(cfg.points),
            tuple(cfg.overlaps),
            dict(cfg.runs),
            cfg.cycles,
            noise,
            cfg.seed,
            cfg.samples_per_segment,
        )
    except ValueError as err:
        raise InputError(f"{name}: {err}") from None
