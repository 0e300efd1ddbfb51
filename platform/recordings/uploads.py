"""Upload handling that streams to disk, hashes on the way and stops at the size limit.

Django's default handlers keep small files in memory; this one always writes to a temporary
file (under ``FILE_UPLOAD_TEMP_DIR``), computes the SHA-256 of the bytes as they arrive (no
second read of a large file) and aborts the request as soon as it passes
``RECORDINGS_MAX_UPLOAD_BYTES``.
"""

from __future__ import annotations

import hashlib

from django.conf import settings
from django.core.files.uploadedfile import TemporaryUploadedFile
from django.core.files.uploadhandler import FileUploadHandler, StopUpload


class HashingTemporaryFileUploadHandler(FileUploadHandler):
    """Write every uploaded file to a temporary file, with ``file.sha256`` set at the end."""

    def new_file(self, *args, **kwargs):
        super().new_file(*args, **kwargs)
        self.file = TemporaryUploadedFile(
            self.file_name, self.content_type, 0, self.charset, self.content_type_extra
        )
        self.digest = hashlib.sha256()
        self.limit = int(getattr(settings, "RECORDINGS_MAX_UPLOAD_BYTES", 2 * 1024**3))
        self.too_large = False

    def receive_data_chunk(self, raw_data, start):
        if start + len(raw_data) > self.limit:
            self.too_large = True
            self.request.upload_too_large = self.file_name
            raise StopUpload(connection_reset=False)
        self.file.write(raw_data)
        self.digest.update(raw_data)
        return None

    def file_complete(self, file_size):
        self.file.seek(0)
        self.file.size = file_size
        self.file.sha256 = self.digest.hexdigest()
        return self.file

    def upload_interrupted(self):
        if hasattr(self, "file"):
            temp_location = self.file.temporary_file_path()
            try:
                self.file.close()
            finally:
                import os

                if os.path.exists(temp_location):
                    os.remove(temp_location)
