"""Kind ``diagnostic``: counts through steps, sleeping between them.

Exercises the queue, progress, cancellation, failure and worker-loss handling without any
science in the way. Settings: ``{"steps": 10, "seconds_per_step": 0.1, "fail_at_step": n}``.
"""

from __future__ import annotations

import time

from jobs.kinds.base import JobKind, RunContext, Setting, SettingsError
from jobs.kinds.fields import float_field, int_field, reject_unknown

MAX_SECONDS = 3600
"""The longest a diagnostic job may count (steps x seconds_per_step)."""


def validate(settings: dict) -> dict:
    reject_unknown(settings, {"steps", "seconds_per_step", "fail_at_step"})
    clean = {
        "steps": int_field(settings, "steps", 10, 1, 100_000),
        "seconds_per_step": float_field(settings, "seconds_per_step", 0.1, 0.0, 60.0),
    }
    if clean["steps"] * clean["seconds_per_step"] > MAX_SECONDS:
        raise SettingsError(
            f"settings.seconds_per_step: {clean['steps']} steps of it last over {MAX_SECONDS} s"
        )
    if settings.get("fail_at_step") is not None:
        clean["fail_at_step"] = int_field(settings, "fail_at_step", 0, 1, clean["steps"])
    return clean


def run(settings: dict, context: RunContext) -> dict:
    started = time.monotonic()
    for step in range(1, settings["steps"] + 1):
        time.sleep(settings["seconds_per_step"])
        if settings.get("fail_at_step") == step:
            raise RuntimeError(f"diagnostic job asked to fail at step {step}")
        context.progress(step / settings["steps"], f"step {step}/{settings['steps']}")
    return {"steps": settings["steps"], "seconds": round(time.monotonic() - started, 3)}


SETTINGS = (
    Setting("steps", "steps to count through (1 to 100000)", default=10),
    Setting("seconds_per_step", "seconds slept at each step (0 to 60)", default=0.1),
    Setting("fail_at_step", "fail on purpose at this step (to see a failure handled)"),
)
KIND = JobKind("diagnostic", validate, run, settings=SETTINGS)
