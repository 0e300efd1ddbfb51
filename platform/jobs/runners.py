"""What each job kind runs: settings validation and a call into the science packages.

A runner is ``run(settings: dict, progress: Progress) -> dict`` (JSON-able results). It never
touches the database itself; the task around it does (``jobs.tasks.run_job``). Add a kind by
adding a :class:`Runner` to :data:`RUNNERS` and a value to ``Job.Kind``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass


class SettingsError(ValueError):
    """Job settings that do not validate; the message names the field and the problem."""


class Progress:
    """Progress reporter handed to runners; throttles writes to at most one per ``every`` s.

    Calling it may raise :class:`jobs.services.JobCancelled` when staff cancelled the job.
    """

    def __init__(self, job_id: int, *, every: float = 0.5) -> None:
        self.job_id = job_id
        self.every = every
        self.started = time.monotonic()
        self._last = 0.0

    def __call__(self, fraction: float, message: str = "", log: str = "") -> None:
        from jobs.services import job_report_progress

        now = time.monotonic()
        if not log and fraction < 1.0 and now - self._last < self.every:
            return
        self._last = now
        elapsed = now - self.started
        eta = elapsed * (1 - fraction) / fraction if fraction > 0 else None
        job_report_progress(
            job_id=self.job_id, fraction=fraction, message=message, log=log, eta_seconds=eta
        )


@dataclass(frozen=True)
class Runner:
    validate: Callable[[dict], dict]
    run: Callable[[dict, Progress], dict]


def _int_field(settings: dict, name: str, default: int, low: int, high: int) -> int:
    value = settings.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise SettingsError(f"settings.{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def _float_field(settings: dict, name: str, default: float, low: float, high: float) -> float:
    value = settings.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise SettingsError(f"settings.{name} must be a number in [{low}, {high}], got {value!r}")
    return float(value)


def _validate_diagnostic(settings: dict) -> dict:
    unknown = set(settings) - {"steps", "seconds_per_step", "fail_at_step"}
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")
    clean = {
        "steps": _int_field(settings, "steps", 10, 1, 100_000),
        "seconds_per_step": _float_field(settings, "seconds_per_step", 0.1, 0.0, 60.0),
    }
    if settings.get("fail_at_step") is not None:
        clean["fail_at_step"] = _int_field(settings, "fail_at_step", 0, 1, clean["steps"])
    return clean


def _run_diagnostic(settings: dict, progress: Progress) -> dict:
    """Count through the steps, sleeping between them: exercises queue, progress, cancel,
    failure and worker-loss handling without any science in the way."""
    started = time.monotonic()
    for step in range(1, settings["steps"] + 1):
        time.sleep(settings["seconds_per_step"])
        if settings.get("fail_at_step") == step:
            raise RuntimeError(f"diagnostic job asked to fail at step {step}")
        progress(step / settings["steps"], f"step {step}/{settings['steps']}")
    return {"steps": settings["steps"], "seconds": round(time.monotonic() - started, 3)}


RUNNERS: dict[str, Runner] = {
    "diagnostic": Runner(_validate_diagnostic, _run_diagnostic),
}


def validate_settings(kind: str, settings: dict) -> dict:
    if not isinstance(settings, dict):
        raise SettingsError(f"settings must be a JSON object, got {type(settings).__name__}")
    runner = RUNNERS.get(kind)
    if runner is None:
        raise SettingsError(f"job kind {kind!r} cannot run in this version (no runner for it)")
    return runner.validate(settings)
