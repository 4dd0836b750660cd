"""The deployment config (interfaces.md "Config"): parsed and validated once, here, with
pydantic; unknown keys are an error. Every process gets the typed objects built from it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from netguide.launch.config.area import AreaPatrolConfig
from netguide.launch.config.fence import FencePatrolConfig
from netguide.launch.config.hosts import HostConfig, check_hosts
from netguide.launch.config.navigate import PlannerConfig
from netguide.launch.errors import InputError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RoadmapConfig(_Strict):
    """``generator`` (seeded by the run's seed) or ``file`` (.map, node-link .json, .graphml);
    with neither, the ``dense-grid`` generator (so ``--set roadmap.width=48`` on the built-in
    config keeps its generator)."""

    generator: Literal["dense-grid", "sparse-random", "sparse-urban", "grid"] | None = None
    file: str | None = None
    width: int = Field(default=16, ge=2, le=1024, description="grid generator")
    height: int = Field(default=16, ge=2, le=1024, description="grid generator")
    obstacles: float = Field(default=0.0, ge=0.0, lt=0.9, description="grid generator: fraction")
    connectivity: Literal[4, 8] = 4

    @model_validator(mode="after")
    def _one_source(self) -> RoadmapConfig:
        if self.generator is not None and self.file is not None:
            raise ValueError("give only one of roadmap.generator and roadmap.file")
        if self.generator is None and self.file is None:
            self.generator = "dense-grid"
        return self


class SensorsConfig(_Strict):
    count: int = Field(default=25, ge=1, le=4096)
    layout: Literal["lattice"] = "lattice"


class RobotsConfig(_Strict):
    count: int = Field(default=50, ge=1, le=100000)
    scenario: Literal["boundary", "west-east", "random"] = "boundary"
    scen: str | None = None
    agents: str | None = None
    on_arrival: Literal["exit", "stay"] = "exit"
    entry: Literal["auto", "queue", "present"] = Field(
        default="auto",
        description="queue: robots wait in entry queues (the seed's protocol); present: every "
        "robot on its start at cycle 0 (MAPF); auto: queue for generated boundary/west-east "
        "scenarios, present otherwise",
    )


class RuntimeConfig(_Strict):
    cycle: Literal["lockstep", "realtime"] = "lockstep"
    period_ms: float = Field(default=1000.0, gt=0)
    phase_timeout_ms: float = Field(default=2000.0, gt=0)


class LimitsConfig(_Strict):
    max_cycles: int | None = Field(
        default=None, ge=1, description="default: 10 x |V| + 10 x robots"
    )
    stall_cycles: int = Field(default=60, ge=1)


class SecurityConfig(_Strict):
    """docs/runtime.md, "Security": who may join a run and what each process may say."""

    auth: bool = True
    acl: bool = True
    tls: bool = False
    #: a CA of the user's (PEM certificate and its key) that signs the run's router
    #: certificate, instead of a CA made for the run
    tls_ca: str | None = None
    tls_ca_key: str | None = None

    @model_validator(mode="after")
    def _acl_needs_auth(self) -> SecurityConfig:
        if self.acl and not self.auth:
            raise ValueError("acl needs auth (the access rules name authenticated users)")
        if (self.tls_ca is None) != (self.tls_ca_key is None):
            raise ValueError("tls_ca and tls_ca_key go together (the CA's certificate and key)")
        if self.tls_ca is not None and not self.tls:
            raise ValueError("tls_ca needs tls: true")
        for name in ("tls_ca", "tls_ca_key"):
            path = getattr(self, name)
            if path is not None and not Path(path).is_file():
                raise ValueError(f"{name}: no such file: {path}")
        return self


class Config(_Strict):
    mission: Literal["navigate", "area-patrol", "fence-patrol"] = "navigate"
    seed: int = 1
    roadmap: RoadmapConfig = Field(default_factory=lambda: RoadmapConfig(generator="dense-grid"))
    sensors: SensorsConfig = Field(default_factory=SensorsConfig)
    robots: RobotsConfig = Field(default_factory=RobotsConfig)
    planner: PlannerConfig = Field(default_factory=PlannerConfig)
    runtime: RuntimeConfig = Field(default_factory=RuntimeConfig)
    limits: LimitsConfig = Field(default_factory=LimitsConfig)
    faults: list[dict[str, Any]] = Field(default_factory=list)
    security: SecurityConfig = Field(default_factory=SecurityConfig)
    area_patrol: AreaPatrolConfig | None = None
    fence_patrol: FencePatrolConfig | None = None
    #: the machines of a deployment across hosts (docs/runtime.md, "Across hosts")
    hosts: list[HostConfig] = Field(default_factory=list)

    @field_validator("hosts")
    @classmethod
    def _hosts(cls, v: list[HostConfig]) -> list[HostConfig]:
        return check_hosts(v)


def _set_path(data: dict[str, Any], dotted: str, raw: str) -> None:
    keys = dotted.split(".")
    cur = data
    for k in keys[:-1]:
        nxt = cur.get(k)
        if nxt is None:
            nxt = {}
            cur[k] = nxt
        if not isinstance(nxt, dict):
            raise InputError(f"--set {dotted}: '{k}' is not a section")
        cur = nxt
    cur[keys[-1]] = yaml.safe_load(raw) if raw != "" else None


def _describe(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = ".".join(str(x) for x in first["loc"]) or "(top level)"
    msg = first["msg"]
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
    return f"{source}: field '{loc}': {msg}"


def load_config(
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    seed: int | None = None,
    defaults: dict[str, Any] | None = None,
) -> Config:
    """Read, override (``key.path=value``) and validate a config; errors name the field."""
    source = str(path) if path is not None else "default config"
    data: dict[str, Any] = dict(defaults or {})
    if path is not None:
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as err:
            raise InputError(f"{p}: cannot read config: {err.strerror}") from err
        try:
            loaded = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise InputError(f"{p}: not valid YAML: {str(err).splitlines()[0]}") from err
        if loaded is None:
            loaded = {}
        if not isinstance(loaded, dict):
            raise InputError(f"{p}: a config must be a mapping of sections")
        data.update(loaded)
    for item in overrides or []:
        if "=" not in item:
            raise InputError(f"--set {item}: expected key.path=value")
        key, raw = item.split("=", 1)
        try:
            _set_path(data, key.strip(), raw)
        except yaml.YAMLError as err:
            raise InputError(f"--set {item}: value is not valid YAML") from err
    if seed is not None:
        data["seed"] = seed
    try:
        cfg = Config.model_validate(data)
    except ValidationError as err:
        raise InputError(_describe(err, source)) from err
    return cfg


#: the ``roadmap`` keys that only the ``grid`` generator reads
GRID_KEYS = ("width", "height", "obstacles", "connectivity")


def resolved(cfg: Config) -> dict[str, Any]:
    """Every field of ``cfg`` (defaults included) except the alternatives it did not select
    (docs/configs.md, "The resolved config"): the roadmap source not given, the grid
    generator's keys under another generator or a file, and the sections of the other
    missions. Loading the result gives ``cfg`` back."""
    data = cfg.model_dump(mode="json")
    if not data.get("hosts"):
        data.pop("hosts", None)
    roadmap = data["roadmap"]
    for key in ("generator", "file"):
        if roadmap.get(key) is None:
            roadmap.pop(key, None)
    if roadmap.get("generator") != "grid":
        for key in GRID_KEYS:
            roadmap.pop(key, None)
    for mission, section in (("area-patrol", "area_patrol"), ("fence-patrol", "fence_patrol")):
        if cfg.mission != mission and data.get(section) is None:
            data.pop(section, None)
    return data


def dump_config(cfg: Config) -> str:
    """The resolved config as YAML (:func:`resolved`)."""
    return yaml.safe_dump(resolved(cfg), sort_keys=False)


def check_top_level(cfg: Config, section: str) -> None:
    """Top-level sections a patrol mission cannot honour are an error, not silently ignored."""
    if cfg.faults:
        raise InputError(f"field 'faults': not supported by mission {cfg.mission} in simulate")
    if getattr(cfg, section) is None:
        raise InputError(
            f"field '{section}': missing; mission {cfg.mission} needs this section "
            f"(see launch/defaults/{cfg.mission}.yaml)"
        )


def top_level_robots(cfg: Config) -> int | None:
    """``robots.count`` when the config (or ``--set``) gave a top-level ``robots`` section."""
    return cfg.robots.count if "robots" in cfg.model_fields_set else None
