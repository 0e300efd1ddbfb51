"""The reads other apps make of the recordings (``recordings.selectors``): what each answers,
in one query (the request-body check reads rigs only here)."""

import pytest

from recordings.selectors import is_active_rig_token
from recordings.services import rig_create_token

pytestmark = pytest.mark.django_db


def test_an_active_rigs_token_is_one_and_a_retired_or_unknown_one_is_not(
    django_assert_num_queries,
):
    rig, token = rig_create_token(name="bench-1")
    retired, retired_token = rig_create_token(name="bench-0")
    retired.active = False
    retired.save()
    with django_assert_num_queries(1):
        assert is_active_rig_token(token=token)
    assert not is_active_rig_token(token=retired_token)
    assert not is_active_rig_token(token=token + "x")
    rig.refresh_from_db()
    assert rig.last_used_at is None, "a read: the check records no use"
