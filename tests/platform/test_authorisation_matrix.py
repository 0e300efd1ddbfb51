"""Who may reach what: every lab URL against every kind of caller.

Callers: an anonymous visitor, a logged-in account without staff rights (a participant), a
rig with its API token, staff, and an admin. Pages answer 302 (to the login) to those who
may not see them; the API answers 401.
"""

import pytest
from django.contrib.auth import get_user_model
from django.test import Client

from jobs.models import Job
from recordings.models import Recording, Subject
from recordings.services import rig_create_token

pytestmark = pytest.mark.django_db

CALLERS = ("anonymous", "participant", "rig", "staff", "admin")


@pytest.fixture
def world():
    users = get_user_model()
    users.objects.create_user("participant", password="a-long-passphrase")
    users.objects.create_user("staff", password="a-long-passphrase", is_staff=True)
    users.objects.create_superuser("admin", password="a-long-passphrase")
    rig, token = rig_create_token(name="bench-1")
    other_rig, _ = rig_create_token(name="bench-2")
    subject = Subject.objects.create(code="S01")
    common = dict(subject=subject, game="maze", file_format="fif", original_name="x.fif", original="recordings/x/original.fif", normalised="recordings/x/normalised_raw.fif", size_bytes=1, sfreq=125.0, n_channels=16, duration_s=1.0, n_markers=1, error_fraction=0.0)  # fmt: skip
    own = Recording.objects.create(rig=rig, sha256="a" * 64, **common)
    theirs = Recording.objects.create(rig=other_rig, sha256="b" * 64, **common)
    job = Job.objects.create(kind="diagnostic", settings={"steps": 1})
    return {"token": token, "own": own.pk, "theirs": theirs.pk, "job": job.pk}


def _client(caller: str, world) -> tuple[Client, dict]:
    client = Client()
    if caller in ("participant", "staff", "admin"):
        client.login(username=caller, password="a-long-passphrase")
    headers = {"HTTP_AUTHORIZATION": f"Token {world['token']}"} if caller == "rig" else {}
    return client, headers


# (method, url template, expected status per caller)
API_TOKEN_ONLY = {c: 401 for c in CALLERS}  # the jobs API reads no cookie and no rig token
PAGE = {"anonymous": 302, "participant": 302, "rig": 302, "staff": 200, "admin": 200}
MATRIX = [
    ("get", "/dashboards/", PAGE),
    ("get", "/dashboards/decoding/", PAGE),
    ("get", "/dashboards/tables/zero-shot.csv", PAGE),
    ("get", "/dashboards/subjectivity/", PAGE),
    ("get", "/dashboards/tables/subjectivity-states.csv", PAGE),
    ("get", "/jobs/", PAGE),
    ("get", "/jobs/workers/", PAGE),
    ("get", "/jobs/workers.json", PAGE),
    ("get", "/jobs/{job}/", PAGE),
    ("get", "/jobs/{job}.json", PAGE),
    ("post", "/jobs/{job}/cancel/", {**PAGE, "staff": 302, "admin": 302}),
    ("post", "/jobs/start/", {**PAGE, "staff": 400, "admin": 400}),  # no kind: the form again
    ("post", "/jobs/start-on-sessions/", {**PAGE, "staff": 400, "admin": 400}),
    ("get", "/api/jobs/", API_TOKEN_ONLY),
    ("get", "/api/jobs/{job}/", API_TOKEN_ONLY),
    ("post", "/api/jobs/", API_TOKEN_ONLY),
    ("post", "/api/jobs/{job}/cancel", API_TOKEN_ONLY),
    ("get", "/api/openapi.json", {c: 200 for c in CALLERS}),
    ("get", "/recordings/", PAGE),
    ("get", "/recordings/upload/", PAGE),
    ("get", "/recordings/{own}/", PAGE),
    ("post", "/recordings/export-bids/", {**PAGE, "staff": 400, "admin": 400}),
    (
        "get",
        "/api/recordings/",
        {"anonymous": 401, "participant": 401, "rig": 200, "staff": 200, "admin": 200},
    ),
    (
        "get",
        "/api/recordings/{own}/",
        {"anonymous": 401, "participant": 401, "rig": 200, "staff": 200, "admin": 200},
    ),
    (
        "get",
        "/api/recordings/{theirs}/",
        {"anonymous": 401, "participant": 401, "rig": 404, "staff": 200, "admin": 200},
    ),
    (
        "post",
        "/api/recordings/",
        {"anonymous": 401, "participant": 401, "rig": 400, "staff": 400, "admin": 400},
    ),
    (
        "get",
        "/admin/",
        {"anonymous": 302, "participant": 302, "rig": 302, "staff": 200, "admin": 200},
    ),
    (
        "get",
        "/admin/recordings/rig/",
        {"anonymous": 302, "participant": 302, "rig": 302, "staff": 403, "admin": 200},
    ),
]


@pytest.mark.parametrize(
    ("method", "url", "expected"), MATRIX, ids=[f"{m} {u}" for m, u, _ in MATRIX]
)
@pytest.mark.parametrize("caller", CALLERS)
def test_each_caller_reaches_only_what_it_may(world, caller, method, url, expected):
    client, headers = _client(caller, world)
    response = getattr(client, method)(url.format(**world), **headers)
    assert response.status_code == expected[caller], response.content[:300]
    if response.status_code == 302 and caller not in ("staff", "admin"):
        assert "/login/" in response["Location"]
