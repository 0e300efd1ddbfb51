"""Files in job records carry their sizes (issue 22): a notebook knows what it downloads."""

import pytest
from django.core.files.base import ContentFile
from django.core.files.storage import default_storage

from jobs.models import Job, JobArtifact
from jobs.services import api_token_create

pytestmark = pytest.mark.django_db


def test_job_file_entries_carry_their_sizes(client, tmp_path, settings, django_user_model):
    settings.MEDIA_ROOT = tmp_path / "media"
    user = django_user_model.objects.create_user("ana", password="x", is_staff=True)
    token = api_token_create(user=user, name="notebook")[1]
    job = Job.objects.create(kind="diagnostic", status="succeeded", settings={"steps": 1})
    sizes = {"a.csv": b"a,b\n1,2\n", "empty.txt": b"", "model.errp.npz": b"PK" * 5000}
    for name, data in sizes.items():
        stored = default_storage.save(f"jobs/{job.pk}/attempt-1/{name}", ContentFile(data))
        JobArtifact.objects.create(job=job, name=name, file=stored)
    lost = default_storage.save(f"jobs/{job.pk}/attempt-1/lost.txt", ContentFile(b"x"))
    JobArtifact.objects.create(job=job, name="lost.txt", file=lost)
    default_storage.delete(lost)
    record = client.get(f"/api/jobs/{job.pk}/", HTTP_AUTHORIZATION=f"Token {token}").json()
    got = {entry["name"]: entry["size_bytes"] for entry in record["files"]}
    assert got == {**{name: len(data) for name, data in sizes.items()}, "lost.txt": None}
    for entry in record["files"]:
        if entry["size_bytes"]:
            body = client.get(entry["url"], HTTP_AUTHORIZATION=f"Token {token}")
            assert len(b"".join(body.streaming_content)) == entry["size_bytes"]
