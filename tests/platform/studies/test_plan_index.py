"""The records path reads a session's plan through ``selectors.plan_index``: the same moves as
the stored plan, read without the plan from the token lookup, decoded once per process."""

from django.test.utils import CaptureQueriesContext


def test_the_index_holds_every_planned_move_with_its_interval(started):
    from studies.selectors import PlanIndex, plan_index

    session, _ = started
    index = plan_index(session)
    assert index == PlanIndex.of(session.plan, session.study.practice_interval_s)
    assert index.practice == tuple((m["action"], m["outcome"]) for m in session.plan["practice"])
    for (interval, trials), stored in zip(index.instances, session.plan["instances"], strict=True):
        assert interval == stored["interval_s"]
        assert [list(t) for t in trials] == [
            [(m["action"], m["outcome"]) for m in trial] for trial in stored["trials"]
        ]
    assert index.trials == sum(len(i["trials"]) for i in session.plan["instances"])


def test_a_lookup_without_the_plan_reads_it_once_then_from_the_cache(started):
    from django.db import connection

    from studies import selectors

    session, token = started
    selectors._plans.clear()
    light = selectors.session_for_token_in(slug="small", token=token, with_plan=False)
    assert "plan" in light.get_deferred_fields()
    with CaptureQueriesContext(connection) as first:
        index = selectors.plan_index(light)
    assert len(first.captured_queries) == 1  # the plan alone, once
    again = selectors.session_for_token_in(slug="small", token=token, with_plan=False)
    with CaptureQueriesContext(connection) as second:
        assert selectors.plan_index(again) is index
    assert second.captured_queries == []


def test_the_cache_forgets_the_least_recently_used_first(started, monkeypatch):
    from studies import selectors
    from studies.services import session_start

    monkeypatch.setattr(selectors, "PLAN_CACHE_SIZE", 2)
    selectors._plans.clear()
    first, _ = started
    second, _ = session_start(study=first.study, source="anonymous")
    third, _ = session_start(study=first.study, source="anonymous")
    for session in (first, second, first, third):
        selectors.plan_index(session)
    assert list(selectors._plans) == [first.public_id, third.public_id]
