"""A rig's token opens the decoder models of decoder jobs trained on that rig's own sessions
(for online decoding on the rig), and nothing else; staff open every job file; everyone else
is sent to the login."""

import pytest
from django.contrib.auth import get_user_model
from django.core.files.base import ContentFile
from django.core.files.storage import default_storage
from django.test import Client

from jobs.models import Job, JobArtifact
from recordings.models import Recording, Subject
from recordings.services import rig_create_token

pytestmark = pytest.mark.django_db

MODEL = b"PK model bytes"


@pytest.fixture
def files(tmp_path, settings):
    settings.MEDIA_ROOT = tmp_path / "media"
    rig, token = rig_create_token(name="bench-1")
    other_rig, _ = rig_create_token(name="bench-2")
    subject = Subject.objects.create(code="S01")
    common = dict(subject=subject, game="maze", file_format="fif", original_name="x.fif", original="recordings/x/original.fif", normalised="recordings/x/normalised_raw.fif", size_bytes=1, sfreq=125.0, n_channels=16, duration_s=1.0, n_markers=1, error_fraction=0.0)  # fmt: skip
    own = Recording.objects.create(rig=rig, sha256="a" * 64, **common)
    theirs = Recording.objects.create(rig=other_rig, sha256="b" * 64, **common)
    staff_upload = Recording.objects.create(rig=None, sha256="c" * 64, **common)
    decoder = Job.objects.create(
        kind="decoder", status="succeeded", settings={"recordings": [own.pk]}
    )
    other = Job.objects.create(
        kind="zeroshot", status="succeeded", settings={"recordings": [own.pk]}
    )
    mixed = Job.objects.create(
        kind="decoder", status="succeeded", settings={"recordings": [own.pk, theirs.pk]}
    )
    staff = Job.objects.create(
        kind="decoder", status="succeeded", settings={"recordings": [staff_upload.pk]}
    )
    for job, name, data in (
        (decoder, "decoder-S01-maze.errp.npz", MODEL),
        (decoder, "notes.csv", b"a,b\n"),
        (other, "decoder-S01-maze.errp.npz", MODEL),
        (mixed, "decoder-S01-maze.errp.npz", MODEL),
        (staff, "decoder-S01-maze.errp.npz", MODEL),
    ):
        stored = default_storage.save(f"jobs/{job.pk}/attempt-1/{name}", ContentFile(data))
        JobArtifact.objects.create(job=job, name=name, file=stored)
    retired, retired_token = rig_create_token(name="bench-0")
    retired.active = False
    retired.save()
    return {
        "decoder": decoder.pk, "other": other.pk, "mixed": mixed.pk, "staff": staff.pk,
        "token": token, "retired": retired_token,
    }  # fmt: skip


def _get(url: str, token: str | None = None, user: str | None = None):
    client = Client()
    if user:
        client.force_login(get_user_model().objects.get(username=user))
    headers = {"HTTP_AUTHORIZATION": f"Token {token}"} if token else {}
    return client.get(url, **headers)


def test_a_rig_token_opens_a_decoder_model(files):
    response = _get(f"/jobs/{files['decoder']}/files/decoder-S01-maze.errp.npz", files["token"])
    assert response.status_code == 200 and b"".join(response.streaming_content) == MODEL


@pytest.mark.parametrize(
    ("path", "status"),
    [
        ("{decoder}/files/notes.csv", 403),  # not a model
        ("{other}/files/decoder-S01-maze.errp.npz", 403),  # not a decoder job
        ("{decoder}/", 302),  # the job page stays a staff page
        ("{decoder}/files/missing.errp.npz", 404),
        ("{mixed}/files/decoder-S01-maze.errp.npz", 404),  # also trained on another rig's data
        ("{staff}/files/decoder-S01-maze.errp.npz", 404),  # on sessions no rig of its uploaded
    ],
)
def test_a_rig_token_opens_nothing_else(files, path, status):
    response = _get("/jobs/" + path.format(**files), files["token"])
    assert response.status_code == status


@pytest.mark.parametrize("token", ["not-a-token", "retired"])
def test_a_bad_or_retired_token_is_refused(files, token):
    token = files["retired"] if token == "retired" else token
    url = f"/jobs/{files['decoder']}/files/decoder-S01-maze.errp.npz"
    assert _get(url, token).status_code == 401


def test_staff_open_every_file_and_others_go_to_the_login(files):
    users = get_user_model()
    users.objects.create_user("staff", password="x-long-passphrase", is_staff=True)
    users.objects.create_user("participant", password="x-long-passphrase")
    url = f"/jobs/{files['decoder']}/files/notes.csv"
    assert _get(url, user="staff").status_code == 200
    for response in (_get(url), _get(url, user="participant")):
        assert response.status_code == 302 and "/login/" in response["Location"]


def test_another_authorization_scheme_is_not_taken_for_a_rig_token(files):
    """A proxy's Basic auth in front of the platform: the staff rules apply, not a 401."""
    users = get_user_model()
    users.objects.create_user("staff", password="x-long-passphrase", is_staff=True)
    client = Client()
    client.force_login(users.objects.get(username="staff"))
    url = f"/jobs/{files['decoder']}/files/notes.csv"
    assert client.get(url, HTTP_AUTHORIZATION="Basic c3RhZmY6eA==").status_code == 200
