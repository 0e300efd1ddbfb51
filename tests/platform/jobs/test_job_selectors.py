"""The reads other apps make of the jobs app (``jobs.selectors``): a jobs-API token's check
for the request-body limits, and the kinds of job by name."""

import pytest

from jobs.selectors import JobKind, is_active_staff_api_token
from jobs.services import api_token_create


@pytest.mark.django_db
def test_an_active_staff_members_token_is_one_and_no_other_is(
    django_user_model, django_assert_num_queries
):
    ana = django_user_model.objects.create_user("ana", password="x", is_staff=True)
    token = api_token_create(user=ana, name="notebook")[1]
    revoked_row, revoked = api_token_create(user=ana, name="old")
    revoked_row.active = False
    revoked_row.save()
    bo = django_user_model.objects.create_user("bo", password="x", is_staff=True)
    of_former_staff = api_token_create(user=bo, name="notebook")[1]
    bo.is_staff = False
    bo.save()
    cy = django_user_model.objects.create_user("cy", password="x", is_staff=True)
    of_inactive_user = api_token_create(user=cy, name="notebook")[1]
    cy.is_active = False
    cy.save()

    with django_assert_num_queries(1):
        assert is_active_staff_api_token(token=token)
    assert not is_active_staff_api_token(token=revoked)
    assert not is_active_staff_api_token(token=of_former_staff)
    assert not is_active_staff_api_token(token=of_inactive_user)
    assert not is_active_staff_api_token(token=token[:-1])
    assert ana.api_tokens.get(name="notebook").last_used_at is None, "a read: no use recorded"


def test_the_kinds_are_the_registered_kinds_names():
    from jobs.kinds import KINDS

    assert set(JobKind.values) == set(KINDS)
    assert JobKind.DECODER == "decoder" and JobKind.ZEROSHOT == "zeroshot"
