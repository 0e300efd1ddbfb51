"""Media files through Django's storage API, on a filesystem or an S3-compatible store.

The platform's media are uploaded sessions (``recordings/<sha>/...``) and job files
(``jobs/<id>/attempt-<n>/...``). They are written and read only through these helpers and the
model ``FileField``s, so ``ERRP_MEDIA_STORAGE=s3`` (``STORAGES["default"]``) moves them to a
bucket without code changes. What stays on local disk, by design, whatever the storage:

- the staging folder of an upload (readers such as MNE's need real files): on a filesystem
  storage inside ``MEDIA_ROOT`` so that storing is one atomic ``rename``; otherwise under
  ``FILE_UPLOAD_TEMP_DIR``, then each file is saved to the storage;
- files a job writes while it runs (a local folder; saved to the storage when it succeeds);
- a stored file that a reader needs as a path (:func:`local_copy`: the file itself on a
  filesystem, a temporary download otherwise; :func:`kept_local_copy` for files read again
  and again, whose downloads are kept in ``MEDIA_CACHE_DIR``, trimmed to
  ``MEDIA_CACHE_BYTES``).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from django.conf import settings
from django.core.files import File
from django.core.files.storage import Storage, default_storage

logger = logging.getLogger(__name__)


def is_local(storage: Storage | None = None) -> bool:
    """True when the storage keeps files as local paths (a ``FileSystemStorage``)."""
    from django.core.files.storage import FileSystemStorage

    return isinstance(storage or default_storage, FileSystemStorage)


def staging_root(storage: Storage | None = None) -> Path:
    """Where an upload is assembled before it is stored (see the module docstring)."""
    if is_local(storage):
        return Path(settings.MEDIA_ROOT) / "recordings" / ".staging"
    return Path(settings.FILE_UPLOAD_TEMP_DIR) / "staging"


@contextlib.contextmanager
def local_copy(name: str, storage: Storage | None = None) -> Iterator[Path]:
    """A local path of the stored file ``name``, for readers that need one (MNE).

    The stored file itself on a filesystem storage; otherwise a temporary download (same
    suffix, under ``FILE_UPLOAD_TEMP_DIR``) removed afterwards.
    """
    storage = storage or default_storage
    if is_local(storage):
        yield Path(storage.path(name))
        return
    folder = Path(tempfile.mkdtemp(prefix="media-", dir=settings.FILE_UPLOAD_TEMP_DIR))
    try:
        target = folder / Path(name).name
        with storage.open(name, "rb") as source, open(target, "wb") as out:
            shutil.copyfileobj(source, out, 1024 * 1024)
        yield target
    finally:
        shutil.rmtree(folder, ignore_errors=True)


KEPT_COPY_MIN_AGE_S = 120
"""A kept download used this recently is never trimmed: another web process may be reading it
(the session page reads its file in several passes)."""


@contextlib.contextmanager
def kept_local_copy(name: str, version: str, storage: Storage | None = None) -> Iterator[Path]:
    """A local path of the stored file ``name`` for a reader that comes back to it (the
    session page reads 10 s of its recording per page view).

    The stored file itself on a filesystem storage. Otherwise the download is kept in
    ``settings.MEDIA_CACHE_DIR`` (shared by the web processes of a host), named by a hash of
    ``name`` and ``version`` (e.g. the content hash: a replaced file is never served from an
    old copy), so the next view reads the local copy instead of downloading the file again;
    the folder is then trimmed to ``settings.MEDIA_CACHE_BYTES``, least recently used first,
    sparing copies used in the last :data:`KEPT_COPY_MIN_AGE_S` seconds.
    """
    storage = storage or default_storage
    if is_local(storage):
        yield Path(storage.path(name))
        return
    folder = Path(settings.MEDIA_CACHE_DIR)
    folder.mkdir(parents=True, exist_ok=True)
    key = hashlib.sha256(f"{name}\0{version}".encode()).hexdigest()[:32]
    target = folder / f"{key}{Path(name).suffix}"
    if target.exists():
        os.utime(target)  # recently used: trimmed last
    else:
        fd, partial = tempfile.mkstemp(dir=folder, prefix=".download-", suffix=".part")
        try:
            with os.fdopen(fd, "wb") as out, storage.open(name, "rb") as source:
                shutil.copyfileobj(source, out, 1024 * 1024)
            os.replace(partial, target)  # whole or not at all, whoever reads it
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(partial)
            raise
        trim_kept_copies(folder, int(settings.MEDIA_CACHE_BYTES), spare=target)
    yield target


def trim_kept_copies(folder: Path, max_bytes: int, spare: Path | None = None) -> list[Path]:
    """Delete the least recently used kept copies until ``folder`` holds at most
    ``max_bytes`` (``spare`` and copies used in the last :data:`KEPT_COPY_MIN_AGE_S` seconds
    stay, so the folder can briefly hold more); the deleted paths."""
    now = time.time()
    copies = []
    for path in folder.iterdir():
        if path.name.startswith(".") or not path.is_file():
            continue  # a download in progress
        with contextlib.suppress(FileNotFoundError):  # trimmed by another process meanwhile
            stat = path.stat()
            copies.append((stat.st_mtime, stat.st_size, path))
    total = sum(size for _, size, _ in copies)
    deleted = []
    for mtime, size, path in sorted(copies, key=lambda c: c[0]):
        if total <= max_bytes:
            break
        if path == spare or now - mtime < KEPT_COPY_MIN_AGE_S:
            continue
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            deleted.append(path)
        total -= size
    if deleted:
        logger.info("media cache: removed %d kept copies from %s", len(deleted), folder)
    return deleted


def store_folder(local_dir: Path, prefix: str, storage: Storage | None = None) -> list[str]:
    """Store every file under ``local_dir`` as ``<prefix>/<relative path>``; their names.

    On a filesystem storage the folder is renamed into place (atomic, no copy; it must be on
    the same disk, see :func:`staging_root`); files left at ``prefix`` by a crash are
    replaced. Elsewhere each file is saved, replacing a leftover of the same name, and any
    failure removes what this call saved. Raises ``OSError`` when storing fails.
    """
    import os

    storage = storage or default_storage
    local_dir = Path(local_dir)
    files = sorted(p for p in local_dir.rglob("*") if p.is_file())
    names = [f"{prefix}/{p.relative_to(local_dir).as_posix()}" for p in files]
    if is_local(storage):
        final = Path(storage.path(prefix))
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            logger.warning("replacing orphaned files at %s", prefix)
            shutil.rmtree(final)
        os.rename(local_dir, final)
        return names
    saved: list[str] = []
    try:
        for path, name in zip(files, names, strict=True):
            if storage.exists(name):
                logger.warning("replacing orphaned file %s", name)
                storage.delete(name)
            with open(path, "rb") as handle:
                stored = storage.save(name, File(handle, name=path.name))
            saved.append(stored)
            if stored != name:
                raise OSError(f"the storage kept {name} as {stored}")
    except Exception as error:
        delete_names(saved, storage)
        if isinstance(error, OSError):
            raise
        raise OSError(f"{type(error).__name__}: {error}") from error
    return names


def delete_names(names: list[str], storage: Storage | None = None) -> None:
    """Remove stored files (missing ones are fine); never raises."""
    storage = storage or default_storage
    for name in names:
        try:
            storage.delete(name)
        except Exception:  # noqa: BLE001 - a cleanup must not hide the original error
            logger.warning("could not remove stored file %s", name, exc_info=True)


def delete_prefix(prefix: str, storage: Storage | None = None) -> None:
    """Remove everything stored under ``prefix`` (a folder on a filesystem storage)."""
    storage = storage or default_storage
    if is_local(storage):
        shutil.rmtree(storage.path(prefix), ignore_errors=True)
        return

    def walk(folder: str) -> list[str]:
        dirs, files = storage.listdir(folder)
        out = [f"{folder}/{f}" for f in files]
        for d in dirs:
            out += walk(f"{folder}/{d}")
        return out

    try:
        delete_names(walk(prefix), storage)
    except Exception:  # noqa: BLE001 - best effort
        logger.warning("could not list %s for removal", prefix, exc_info=True)
