"""JSON shapes of the API (what api/README.md documents and the OpenAPI schema publishes)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from api.problems import ErrorItem

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]


def when(t: float) -> datetime:
    """A Unix time as an aware UTC datetime (ISO 8601 in JSON)."""
    return datetime.fromtimestamp(t, UTC)


def iso(t: float | None) -> datetime | None:
    return when(t) if t is not None else None


class Progress(BaseModel):
    phase: str | None = Field(default=None, description="e.g. 'load', 'solve', 'writing'.")
    done: int | None = Field(default=None, description="Steps of the phase done (orders scored).")
    total: int | None = Field(default=None, description="Steps of the phase (orders to score).")
    fraction: float | None = Field(default=None, ge=0, le=1, description="done / total when known.")


class JobError(BaseModel):
    title: str
    detail: str | None = None
    errors: list[ErrorItem] = Field(default_factory=list)


class FileLink(BaseModel):
    name: str
    url: str
    bytes: int


class JobLinks(BaseModel):
    self: str
    events: str
    report: str | None = None
    files_zip: str | None = None


class Job(BaseModel):
    """A job as the API shows it."""

    id: str
    status: JobStatus
    cell: str = Field(description="The cell's name.")
    robots: list[str]
    origin: str = Field(description="'upload', 'json' or 'example:<name>'.")
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    attempts: int = Field(description="Times a worker started on it (restarts count).")
    progress: Progress
    error: JobError | None = None
    summary: dict[str, Any] | None = Field(
        None, description="Chosen sequence and per-robot costs, once succeeded."
    )
    files: list[FileLink] = Field(default_factory=list, description="Outputs, once succeeded.")
    links: JobLinks


class JobList(BaseModel):
    jobs: list[Job]


class CycleProblem(BaseModel):
    severity: Literal["warning", "error"]
    message: str
    line: int | None = None
    field: str | None = None


class Cycle(BaseModel):
    """An uploaded logged cycle, parsed and checked."""

    id: str
    filename: str
    format: Literal["emi", "log"]
    robot_model: str
    samples: int
    n_joints: int
    duration_s: float
    problems: list[CycleProblem]
    source: dict[str, str] = Field(description="Use this as a robot's 'source' in a JSON cell.")
    created_at: datetime


class JsonJobRequest(BaseModel):
    """A job from a JSON cell; a robot's source may be ``{"cycle": "<cycle id>"}``."""

    cell: dict[str, Any] = Field(description="The cell as JSON (see schemas/cell.schema.json).")


class CheckProblem(ErrorItem):
    severity: Literal["error", "warning"]
    code: str = Field(description="Stable short name, e.g. 'zone-empty', 'data', 'schema'.")


class CheckResult(BaseModel):
    """Same answer as ``cellplan check``: valid, and one line per problem."""

    valid: bool = Field(description="No problem is an error (`cellplan check` exits 0).")
    file: str
    problems: list[CheckProblem]
    lines: list[str] = Field(description="'file:line: message', as the CLI prints them.")


class Example(BaseModel):
    name: str
    title: str
    description: str | None = None
    robots: list[str]
    zones: list[str]
    files: list[str] = Field(description="Data files the cell names.")
    available: bool = Field(description="Every data file is there (else it cannot run).")
    jobs_url: str = Field(description="POST here to run it.")


class ExampleList(BaseModel):
    examples: list[Example]


class Health(BaseModel):
    status: Literal["ok", "unavailable"]
    checks: dict[str, str] = Field(default_factory=dict)
