"""Media go through Django's storage API: with a storage that has no local paths (Django's
InMemoryStorage standing in for S3, offline) uploads, downloads, jobs and the BIDS export work
and nothing is written into MEDIA_ROOT; a storage failure leaves nothing behind."""

import io
import zipfile

import pytest
from django.core.files.storage import InMemoryStorage, default_storage
from django.core.files.uploadedfile import SimpleUploadedFile

from recordings.models import Recording
from recordings.services import UploadRejected, recording_upload

pytestmark = pytest.mark.django_db


class FailingStorage(InMemoryStorage):
    """Fails to save the second file of an upload, as a network store may."""

    saves = 0

    def _save(self, name, content):
        FailingStorage.saves += 1
        if FailingStorage.saves == 2:
            raise ConnectionError("the bucket went away")
        return super()._save(name, content)


@pytest.fixture
def remote_storage(settings):
    settings.STORAGES = {
        **settings.STORAGES,
        "default": {"BACKEND": "django.core.files.storage.InMemoryStorage"},
    }
    return default_storage


def _stored_files(storage, folder: str) -> list[str]:
    dirs, files = storage.listdir(folder)
    out = [f"{folder}/{f}" for f in files]
    for d in dirs:
        out += _stored_files(storage, f"{folder}/{d}")
    return out


def _files_under(folder) -> list:
    return sorted(p for p in folder.rglob("*") if p.is_file()) if folder.exists() else []


def test_uploads_downloads_jobs_and_exports_use_the_storage(
    remote_storage, maze_fif, media_root, admin_client
):
    from core import media
    from jobs.services import job_create
    from jobs.tasks import run_job

    assert not media.is_local()
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    recording = recording_upload(upload=upload, subject_code="S01", game="maze")
    assert remote_storage.exists(recording.original.name)
    assert remote_storage.exists(recording.normalised.name)
    with remote_storage.open(recording.original.name, "rb") as handle:
        assert handle.read() == maze_fif.read_bytes()  # the original bytes, unmodified

    response = admin_client.get(f"/recordings/{recording.pk}/original")
    assert b"".join(response.streaming_content) == maze_fif.read_bytes()

    job = job_create(kind="decoder", settings={"recordings": [recording.pk], "n_splits": 3})
    run_job.run(job.pk)  # reads the normalised FIF through a temporary local copy
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    (artifact,) = job.artifacts.all()
    assert remote_storage.exists(artifact.file.name)
    assert artifact.file.name.startswith(f"jobs/{job.pk}/attempt-1/")
    with remote_storage.open(artifact.file.name, "rb") as handle:
        stored = handle.read()
    model = admin_client.get(f"/jobs/{job.pk}/files/{artifact.name}")
    assert stored.startswith(b"PK") and b"".join(model.streaming_content) == stored

    export = admin_client.post("/recordings/export-bids/", {"recording": [recording.pk]})
    archive = zipfile.ZipFile(io.BytesIO(b"".join(export.streaming_content)))
    assert "errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.edf" in archive.namelist()

    assert _files_under(media_root) == []  # nothing on the local media folder


def test_a_storage_failure_stores_nothing(settings, maze_fif):
    settings.STORAGES = {
        **settings.STORAGES,
        "default": {"BACKEND": f"{__name__}.FailingStorage"},
    }
    FailingStorage.saves = 0
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    with pytest.raises(UploadRejected) as rejected:
        recording_upload(upload=upload, subject_code="S01", game="maze")
    assert rejected.value.code == "storage_error" and rejected.value.status == 500
    assert "the bucket went away" in rejected.value.message
    assert FailingStorage.saves == 2
    assert not Recording.objects.exists()
    assert _stored_files(default_storage, "recordings") == []  # the first file was removed


def test_the_filesystem_storage_still_stores_by_rename(maze_fif, media_root):
    from core import media

    assert media.is_local()
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    recording = recording_upload(upload=upload, subject_code="S01", game="maze")
    stored = media_root / recording.original.name
    assert stored.read_bytes() == maze_fif.read_bytes()
    assert not any((media_root / "recordings" / ".staging").iterdir())
