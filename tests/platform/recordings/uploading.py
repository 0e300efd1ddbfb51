"""The rig API's upload request, as the recordings tests send it."""

from __future__ import annotations

from pathlib import Path

from django.core.files.uploadedfile import SimpleUploadedFile


def post_recording(
    client, path: Path, token: str | None, *, name: str | None = None,
    markers: Path | None = None, **fields,
):  # fmt: skip
    """``POST /api/recordings/`` of the file ``path`` (sent as ``name``), subject S01 and game
    maze unless ``fields`` say otherwise, with ``Authorization: Token <token>`` (none: no
    header) and an optional marker table."""
    data = {"subject": "S01", "game": "maze", **fields}
    data["file"] = SimpleUploadedFile(name or path.name, Path(path).read_bytes())
    if markers is not None:
        data["markers"] = SimpleUploadedFile(markers.name, markers.read_bytes())
    headers = {"HTTP_AUTHORIZATION": f"Token {token}"} if token else {}
    return client.post("/api/recordings/", data, **headers)
