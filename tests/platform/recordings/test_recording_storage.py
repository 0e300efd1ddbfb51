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
def remote_storage(settings, tmp_path):
    settings.STORAGES = {
        **settings.STORAGES,
        "default": {"BACKEND": "django.core.files.storage.InMemoryStorage"},
    }
    settings.MEDIA_CACHE_DIR = tmp_path / "media-cache"
    return default_storage


class CountingStorage(InMemoryStorage):
    """Counts the files opened for reading, as the bill of a bucket would."""

    opened: list[str] = []

    def _open(self, name, mode="rb"):
        CountingStorage.opened.append(name)
        return super()._open(name, mode)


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


def test_a_storage_failure_stores_nothing(settings, maze_fif, caplog):
    settings.STORAGES = {
        **settings.STORAGES,
        "default": {"BACKEND": f"{__name__}.FailingStorage"},
    }
    FailingStorage.saves = 0
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    with pytest.raises(UploadRejected) as rejected:
        recording_upload(upload=upload, subject_code="S01", game="maze")
    assert rejected.value.code == "storage_error" and rejected.value.status == 500
    # the storage's own text (it may name server paths) goes to the log, not to the client
    assert "the bucket went away" not in rejected.value.message
    assert "the bucket went away" in caplog.text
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


def test_the_session_page_downloads_a_remote_session_once(
    settings, tmp_path, maze_fif, admin_client
):
    """Paging through a session on S3 reads the kept local copy, not the bucket, each time."""
    settings.STORAGES = {
        **settings.STORAGES,
        "default": {"BACKEND": f"{__name__}.CountingStorage"},
    }
    settings.MEDIA_CACHE_DIR = tmp_path / "media-cache"
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    recording = recording_upload(upload=upload, subject_code="S01", game="maze")
    CountingStorage.opened = []
    for page in ("", "?t=10", "?t=20", "?channel=Cz"):
        response = admin_client.get(f"/recordings/{recording.pk}/{page}")
        assert response.status_code == 200
        assert b"unreadable" not in response.content
    assert CountingStorage.opened == [recording.normalised.name]
    (kept,) = (tmp_path / "media-cache").iterdir()
    assert kept.suffix == ".fif" and kept.stat().st_size == default_storage.size(
        recording.normalised.name
    )


def test_kept_copies_are_trimmed_least_recently_used_first(tmp_path):
    import os
    import time

    from core import media

    now = time.time()
    ages = {"old.fif": 3600, "middle.fif": 1800, "recent.fif": 600, "in-use.fif": 5}
    for name, age in ages.items():
        path = tmp_path / name
        path.write_bytes(b"x" * 100)
        os.utime(path, (now - age, now - age))
    (tmp_path / ".download-abc.part").write_bytes(b"x" * 1000)  # another process downloading
    deleted = media.trim_kept_copies(tmp_path, max_bytes=250)
    assert sorted(p.name for p in deleted) == ["middle.fif", "old.fif"]
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == [".download-abc.part", "in-use.fif", "recent.fif"]
    # A copy in use is spared even when the folder stays over its size.
    assert media.trim_kept_copies(tmp_path, max_bytes=0) == [tmp_path / "recent.fif"]
    assert (tmp_path / "in-use.fif").exists()
