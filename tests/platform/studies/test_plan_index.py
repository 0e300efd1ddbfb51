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


def test_the_records_lookup_is_one_statement_and_reads_other_fields_on_use(started):
    """The light lookup builds the session and its study from one plain statement; a field
    it did not read is deferred (loaded when used), never a default standing in for it."""
    from django.db import connection

    from studies import selectors

    session, token = started
    with CaptureQueriesContext(connection) as lookup:
        light = selectors.session_for_token_in(slug="small", token=token, with_plan=False)
        assert light.study.slug == "small"
        assert light.study.practice_interval_s == session.study.practice_interval_s
    assert len(lookup.captured_queries) == 1
    assert (light.pk, light.public_id, light.status) == (
        session.pk,
        session.public_id,
        session.status,
    )
    assert type(light.public_id) is type(session.public_id)  # a UUID on every backend
    assert light.study.survey_items == session.study.survey_items  # deferred: read on use
    assert light.plan == session.plan and light.seed == session.seed
    assert selectors.session_for_token_in(slug="other", token=token, with_plan=False) is None
    assert selectors.session_for_token_in(slug="small", token=token + "x", with_plan=False) is None
