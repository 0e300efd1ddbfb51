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
  filesystem, a temporary download otherwise).
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import tempfile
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
