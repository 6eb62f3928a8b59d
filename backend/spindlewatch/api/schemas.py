"""Request and response bodies of /api/v1 (pydantic; they make the OpenAPI schema)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$"

TraceKind = Literal["process", "identification", "calibration"]
TorqueSignal = Literal["actual", "setpoint"]
PositionSide = Literal["load", "motor"]
Quantity = Literal["fr", "fa", "p", "revs", "damage"]
MaintenanceKind = Literal["bearing_replaced", "spindle_replaced", "re_preloaded",
                          "recommissioned"]


class MachineIn(BaseModel):
    """A machine: a name usable in MQTT topics and its description (the TOML as JSON)."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(pattern=NAME_PATTERN, description="letters, digits, _ . - (<= 100)")
    description: dict[str, Any] = Field(
        description="machine description: sample_rate_hz, axes.{x,y,z}, optional spindle")


class MachineOut(BaseModel):
    id: int
    name: str
    description: dict[str, Any]
    model_version: int | None
    created_at: str
    updated_at: str


class UploadAccepted(BaseModel):
    trace_id: int
    job_id: int
    status: str
    model_version: int | None
    waits_for_job: int | None = None
    warnings: list[dict[str, Any]] = []
    links: dict[str, str]


class TraceOut(BaseModel):
    id: int
    machine_id: int
    kind: str
    source: str
    n_samples: int
    fs_hz: float
    t_start: float = Field(description="epoch seconds of trace time 0")
    duration_s: float
    tool_length_mm: float | None
    torque_signal: str
    position_side: str
    model_version: int | None
    stream_id: str | None
    segment_index: int | None
    sha256: str
    created_at: str


class JobOut(BaseModel):
    id: int
    machine_id: int
    kind: str
    trace_id: int
    status: Literal["queued", "running", "done", "failed"]
    attempts: int
    max_attempts: int
    progress: float
    error: str | None
    model_version: int | None
    depends_on: int | None
    batch_id: int | None
    result: dict[str, Any]
    created_at: str
    started_at: str | None
    finished_at: str | None
    run_seconds: float | None
    detail: str | None = Field(None, description=(
        "what the job is doing or waiting for, in words: e.g. 'waiting for identification job "
        "7 (running, attempt 1 of 3)' while the machine's first drive model is being "
        "identified, the retry after a failed attempt, the model version it ran with"))


class BatchOut(BaseModel):
    id: int
    machine_id: int
    kind: str
    model_version: int | None
    total: int
    done: int
    failed: int
    progress: float


class Series(BaseModel):
    """A downsampled series: bucket start times [epoch s] with mean, min and max per bucket."""

    t: list[float]
    mean: list[float]
    min: list[float]
    max: list[float]
    rms: list[float] | None = None
    n: list[int] | None = None


class ForcesOut(BaseModel):
    machine_id: int
    start: float
    end: float
    max_points: int
    unit: str = "N"
    axes: dict[str, Series]


class HistoryOut(BaseModel):
    machine_id: int
    bearing: str
    quantity: str
    unit: str
    level_s: int = Field(description="stored aggregate level used: 1, 60 or 3600 s")
    start: float
    end: float
    series: Series
    events: list[dict[str, Any]]


class BearingDamage(BaseModel):
    bearing: str
    damage: float = Field(description="Miner damage since the last replacement [-]")
    damage_total_history: float = Field(description="all stored history, across replacements")
    since: float | None = Field(description="epoch s of the replacement damage counts from")
    revs: float
    operating_hours: float
    damage_rate_per_hour: float | None
    residual_life_hours: float | None = Field(
        description="spindle-running hours to the 90 % life at the recent load spectrum")
    residual_life_days: float | None = Field(description="calendar days at the observed duty")
    residual_life_low_hours: float | None
    residual_life_high_hours: float | None
    survival_probability: float | None
    forecast: dict[str, list[float]] = Field(
        description="t/damage: cumulative history [epoch s, -]; future_t, future_damage, "
                    "future_survival(_low/_high): forecast at the recent duty")


class DamageOut(BaseModel):
    machine_id: int
    model_version: int | None
    bearings: list[BearingDamage]


class MaintenanceIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: MaintenanceKind
    at: float | None = Field(default=None, description="epoch s; default now")
    bearing: str | None = Field(default=None, max_length=50,
                                description="the bearing concerned; none = whole spindle")
    note: str = Field(default="", max_length=2000)


class MaintenanceOut(BaseModel):
    id: int
    machine_id: int
    kind: str
    bearing: str | None
    at: float
    note: str
    created_at: str


class FleetMachine(BaseModel):
    id: int
    name: str
    model_version: int | None
    worst_bearing: str | None
    worst_damage: float | None
    worst_residual_life_hours: float | None
    worst_survival_probability: float | None
    last_data_at: float | None
    jobs_unfinished: int
    jobs_failed: int


class FleetOut(BaseModel):
    machines: list[FleetMachine]
