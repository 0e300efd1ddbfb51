"""A job kind is one object in one registry: registering a throwaway one is all it takes to
create, run, fan out, gather and follow up jobs of it; the system check keeps the registry
and ``Job.Kind`` in step."""

from __future__ import annotations

import pytest

from jobs.checks import job_kinds_check
from jobs.kinds import (
    KINDS,
    FollowUp,
    JobKind,
    Outcome,
    Part,
    SettingsError,
    get_kind,
    registered,
)
from jobs.models import Job
from jobs.services import job_create, job_gather
from jobs.tasks import run_job

pytestmark = pytest.mark.django_db


def _validate_n(settings: dict) -> dict:
    if set(settings) != {"n"} or not isinstance(settings["n"], int):
        raise SettingsError("settings.n must be an integer")
    return settings


def _count(settings: dict, context) -> dict:
    context.progress(0.5, "half way")
    (context.artifact_dir / "count.txt").write_text(str(settings["n"]))
    return {"n": settings["n"], "job": context.job_id}


def test_a_new_kind_runs_with_nothing_but_its_object():
    with registered(JobKind("throwaway", _validate_n, _count, queue="rl")):
        with pytest.raises(SettingsError, match="settings.n"):
            job_create(kind="throwaway", settings={"n": "three"})
        job = job_create(kind="throwaway", settings={"n": 3})
        assert job.queue == "rl"  # the kind's queue
        run_job.run(job.pk)
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    assert job.result == {"n": 3, "job": job.pk}
    assert [a.name for a in job.artifacts.all()] == ["count.txt"]
    assert job.artifacts.get().file.read() == b"3"


def test_a_kind_that_fans_out_plans_parts_and_gathers_them():
    def plan(settings):
        return [Part("throwaway_part", {"n": i}) for i in range(settings["n"])]

    def gather(settings, parts, context):
        assert all(p.kind == "throwaway_part" and p.wall_s >= 0 for p in parts)
        (context.artifact_dir / "sum.txt").write_text("ok")
        return {"sum": sum(p.result["n"] for p in parts), "parent": context.job_id}

    parent_kind = JobKind("throwaway_split", _validate_n, plan=plan, gather=gather)
    part_kind = JobKind("throwaway_part", _validate_n, _count, is_part=True)
    with registered(parent_kind), registered(part_kind):
        parent = job_create(kind="throwaway_split", settings={"n": 3})
        run_job.run(parent.pk)
        children = list(parent.children.order_by("pk"))
        assert [c.settings for c in children] == [{"n": 0}, {"n": 1}, {"n": 2}]
        for child in children:
            run_job.run(child.pk)
        job_gather(parent_id=parent.pk)
    parent.refresh_from_db()
    assert parent.status == "succeeded", parent.error
    assert parent.result == {"sum": 3, "parent": parent.pk}
    assert [a.name for a in parent.artifacts.all()] == ["sum.txt"]


def test_a_plan_may_only_name_part_kinds():
    kind = JobKind(
        "throwaway_split", _validate_n, plan=lambda s: [Part("diagnostic", {})], gather=dict
    )
    with registered(kind):
        job = job_create(kind="throwaway_split", settings={"n": 1})
        run_job.run(job.pk)
    job.refresh_from_db()
    assert job.status == "failed" and "planned a 'diagnostic', not a part" in job.error
    assert not Job.objects.filter(parent=job).exists()


def test_follow_ups_are_returned_and_queued_when_the_job_succeeds():
    def run(settings, context):
        return Outcome({"done": True}, [FollowUp("diagnostic", {"steps": 2})])

    with registered(JobKind("throwaway", _validate_n, run)):
        job = job_create(kind="throwaway", settings={"n": 1})
        run_job.run(job.pk)
    job.refresh_from_db()
    follow_up = Job.objects.get(pk=job.result["queued_jobs"]["diagnostic"])
    assert job.result["done"] is True
    assert follow_up.status == "queued" and follow_up.settings["steps"] == 2


def test_the_system_check_catches_a_kind_missing_from_either_side():
    assert job_kinds_check() == []
    with registered(JobKind("throwaway", _validate_n, _count)):
        errors = job_kinds_check()
    assert [e.id for e in errors] == ["errp.E010"]
    assert "'throwaway' (jobs.kinds.KINDS) is not a Job.Kind value" in errors[0].msg
    removed = KINDS.pop("diagnostic")
    try:
        errors = job_kinds_check()
    finally:
        KINDS["diagnostic"] = removed
    assert "Job.Kind 'diagnostic' has no job kind" in errors[0].msg


def test_a_kind_object_is_checked_when_it_is_made():
    with pytest.raises(ValueError, match="give run, or plan and gather"):
        JobKind("half", _validate_n, plan=lambda s: [])
    with pytest.raises(ValueError, match="give run, or plan and gather"):
        JobKind("both", _validate_n, _count, plan=lambda s: [], gather=dict)
    with pytest.raises(ValueError, match="queue 'gpu' not in"):
        JobKind("elsewhere", _validate_n, _count, queue="gpu")
    with pytest.raises(ValueError, match="already"), registered(KINDS["diagnostic"]):
        pass
    with pytest.raises(SettingsError, match="unknown job kind 'mine'"):
        get_kind("mine")


def test_every_kind_says_where_it_runs_and_what_it_is():
    assert {k.name for k in KINDS.values() if k.is_part} == {"rl_run", "reproduce_decoding"}
    assert {k.name for k in KINDS.values() if k.fans_out} == {"rl", "reproduce"}
    assert {k.name for k in KINDS.values() if k.queue == "rl"} == {
        "rl",
        "rl_run",
        "reproduce",
        "reproduce_decoding",
    }
    assert {k.name for k in KINDS.values() if k.rig_files} == {"decoder"}


def test_a_result_with_nan_is_stored_with_null_and_the_job_succeeds():
    def run(settings, context):
        return {"auc": float("nan"), "per_fold": [0.5, float("inf")], "n": 2}

    with registered(JobKind("throwaway", _validate_n, run)):
        job = job_create(kind="throwaway", settings={"n": 1})
        run_job.run(job.pk)
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    assert job.result == {"auc": None, "per_fold": [0.5, None], "n": 2}


def test_a_result_that_cannot_be_stored_fails_the_job_with_the_reason():
    def run(settings, context):
        return {"subjects": {"S01", "S02"}}  # a set: not JSON

    with registered(JobKind("throwaway", _validate_n, run)):
        job = job_create(kind="throwaway", settings={"n": 1})
        run_job.run(job.pk)
    job.refresh_from_db()
    assert job.status == "failed"
    assert "the result could not be stored" in job.error and "set" in job.error
