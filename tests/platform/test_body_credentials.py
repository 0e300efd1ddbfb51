"""The request-body check's credential look-up (``core.body_limits.check_body_credential``)
stays cheap: it runs before a large body is read, one query per kind of token it tries (the
rig's, then the jobs API's, through their apps' selectors), and it records no use."""

import pytest

from core.body_limits import check_body_credential, jobs_api_limit, upload_limit
from jobs.services import api_token_create
from recordings.services import rig_create_token

pytestmark = pytest.mark.django_db


def test_a_rig_token_is_one_query_and_a_jobs_token_or_a_made_up_one_two(
    django_user_model, django_assert_num_queries
):
    rig, rig_token = rig_create_token(name="bench-1")
    ana = django_user_model.objects.create_user("ana", password="x", is_staff=True)
    jobs_token = api_token_create(user=ana, name="notebook")[1]

    with django_assert_num_queries(1):
        credential = check_body_credential(token=rig_token, session_key="")
    assert (credential.kind, credential.limit) == ("rig", upload_limit())
    with django_assert_num_queries(2):
        credential = check_body_credential(token=jobs_token, session_key="")
    assert (credential.kind, credential.limit) == ("jobs_api", jobs_api_limit())
    with django_assert_num_queries(2):
        assert check_body_credential(token="made-up", session_key="") is None
    with django_assert_num_queries(0):
        assert check_body_credential(token="x" * 257, session_key="") is None
    rig.refresh_from_db()
    assert rig.last_used_at is None
    assert ana.api_tokens.get().last_used_at is None
