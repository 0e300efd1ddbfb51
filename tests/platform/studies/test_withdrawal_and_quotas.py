"""Data protection and recruitment: staff withdraw or erase one participant's data (logged,
nothing half deleted, the person not admitted again), and quotas per crowd source stop
admissions when a source's places are taken."""

from __future__ import annotations

import pytest

from studies.models import AuditEntry, MoveEvent, Participant, StudySession, SurveyResponse
from tests.platform.studies.test_study_pages import PROLIFIC, consent

pytestmark = pytest.mark.django_db


@pytest.fixture
def staff(client, django_user_model):
    user = django_user_model.objects.create_user("dpo", password="x", is_staff=True)
    client.force_login(user)
    return client


@pytest.fixture
def taken(small_study, browser_records):
    """A Prolific participant's session with every move and survey held."""
    from studies.keys import participant_key
    from studies.services import records_ingest, session_start
    from studies.validation import parse_batch

    key = participant_key(source="prolific", worker_id=PROLIFIC["PROLIFIC_PID"])
    session, _token = session_start(study=small_study, source="prolific", key=key)
    records = browser_records(session)
    batch, parsed = parse_batch({"batch": 1, "records": records}, max_records=len(records))
    records_ingest(session=session, batch=batch, records=parsed)
    assert session.moves.exists() and session.surveys.exists()
    return session


def test_withdrawal_deletes_the_data_keeps_the_key_and_logs_it(staff, client, taken, small_study):
    participant = taken.participant
    url = f"/staff/studies/{small_study.slug}/participants/{participant.pk}/withdraw/"
    wrong = staff.post(url, {"action": "withdraw", "confirm": "999"})
    assert wrong.status_code == 400 and wrong["Content-Type"].startswith("text/html")
    page = wrong.content.decode()
    # a styled page (the staff layout, the participants table) with the reason beside it
    refused = page.split('id="withdraw-refused"')[1].split("</p>")[0]
    assert f"Participant #{participant.pk}" in refused and "nothing was withdrawn" in refused
    assert "type the participant number" in refused and 'id="participants"' in page
    assert "<footer>" in page
    assert StudySession.objects.filter(pk=taken.pk).exists()  # nothing deleted on a refusal
    moves, surveys = taken.moves.count(), taken.surveys.count()
    done = staff.post(
        url, {"action": "withdraw", "confirm": str(participant.pk), "reason": "asked by email"}
    )
    assert done.status_code == 302
    assert not StudySession.objects.filter(pk=taken.pk).exists()
    assert not MoveEvent.objects.filter(session_id=taken.pk).exists()
    assert not SurveyResponse.objects.filter(session_id=taken.pk).exists()
    participant.refresh_from_db()
    assert participant.withdrawn_at is not None
    entry = AuditEntry.objects.get()
    assert entry.actor == "dpo" and entry.action == "withdraw" and entry.reason == "asked by email"
    assert entry.deleted == {"sessions": 1, "moves": moves, "surveys": surveys}
    assert PROLIFIC["PROLIFIC_PID"] not in entry.participant_ref
    assert participant.key not in entry.participant_ref  # only the key's first characters
    page = staff.get(f"/staff/studies/{small_study.slug}/participants/").content.decode()
    assert "asked by email" in page and f"#{participant.pk}" in page and "withdrawn" in page
    # the same person, back through the Prolific link: told, not admitted again
    client.logout()
    again = client.get(f"/study/{small_study.slug}/", PROLIFIC)
    assert again.status_code == 410 and "You withdrew" in again.content.decode()


def test_erasure_deletes_the_key_too(staff, taken, small_study):
    participant = taken.participant
    url = f"/staff/studies/{small_study.slug}/participants/{participant.pk}/withdraw/"
    assert staff.post(url, {"action": "erase", "confirm": str(participant.pk)}).status_code == 302
    assert not Participant.objects.filter(pk=participant.pk).exists()
    assert AuditEntry.objects.get().action == "erase"
    assert staff.post(url, {"action": "erase", "confirm": str(participant.pk)}).status_code == 404


def test_only_staff_withdraw_and_only_known_actions(client, staff, taken, small_study):
    url = f"/staff/studies/{small_study.slug}/participants/{taken.participant.pk}/withdraw/"
    assert (
        staff.post(url, {"action": "shred", "confirm": str(taken.participant.pk)}).status_code
        == 400
    )
    staff.logout()
    anonymous = client.post(url, {"action": "erase", "confirm": str(taken.participant.pk)})
    assert anonymous.status_code == 302 and "/accounts/login/" in anonymous["Location"]
    assert StudySession.objects.filter(pk=taken.pk).exists()


def test_a_sources_quota_stops_admissions_and_withdrawals_free_places(client, small_study):
    from studies.services import StudyFull, participant_withdraw, session_start

    small_study.quotas = {"anonymous": 1}
    small_study.save()
    first = consent(client, small_study.slug)
    assert first.status_code == 303
    full = consent(fresh_client(), small_study.slug)
    assert full.status_code == 200 and "This study is full" in full.content.decode()
    assert Participant.objects.filter(study=small_study).count() == 1
    with pytest.raises(StudyFull):
        session_start(study=small_study, source="anonymous")
    participant_withdraw(participant=Participant.objects.get(), actor="dpo")
    assert session_start(study=small_study, source="anonymous")[0].pk  # a place again
    prolific = consent(fresh_client(), small_study.slug, PROLIFIC)  # no quota for this source
    assert prolific.status_code == 303


def fresh_client():
    from django.test import Client

    return Client()


def test_quotas_are_validated_with_the_study():
    from django.core.exceptions import ValidationError

    from studies.models import Study

    for bad in ({"facebook": 3}, {"prolific": -1}, {"prolific": "10"}, [1]):
        study = Study(slug="q", title="q", quotas=bad)
        with pytest.raises(ValidationError) as error:
            study.clean()
        assert "quotas" in error.value.message_dict


def test_the_quota_sources_are_the_participant_sources():
    from studies.validation import SOURCES

    assert set(SOURCES) == set(Participant.Source.values)
