"""Decoder models for the rig: a local file, or a decoder job's file on the platform
(downloaded with the rig's token into a cache, through :mod:`rig.platform_http`)."""

from __future__ import annotations

import hashlib
import http.client
import os
from pathlib import Path
from urllib.parse import urlsplit

from rig.platform_http import open_connection


class OnlineError(ValueError):
    """A model source the rig cannot use: a bad URL, a refused or failed download."""


def fetch_model(
    url: str, *, token: str | None, cache_dir: str | Path, timeout: float = 60.0
) -> Path:
    """Download a model file from the platform (a decoder job's artefact URL) into a cache.

    Parameters
    ----------
    url : str
        ``http(s)://HOST/jobs/<id>/files/<name>.errp.npz``.
    token : str or None
        The rig's API token, sent as ``Authorization: Token <token>``.
    cache_dir : path
        Where the file is kept (``<sha256(url)[:16]>-<name>``); written to a temporary name
        and renamed, so an interrupted download never leaves a half file in place.

    Returns
    -------
    path : Path
        The downloaded (or already cached) file.

    Raises
    ------
    OnlineError
        Unreachable server, an answer other than 200 (the status and reason are named).
    """
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise OnlineError(f"model URL must be http(s)://..., got {url!r}")
    name = os.path.basename(parts.path) or "model.errp.npz"
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    target = cache_dir / f"{hashlib.sha256(url.encode()).hexdigest()[:16]}-{name}"
    if target.is_file():
        return target
    conn = open_connection(parts, timeout=timeout)
    path = parts.path + (f"?{parts.query}" if parts.query else "")
    tmp = target.with_name(target.name + ".part")
    try:
        conn.putrequest("GET", path)
        if token:
            conn.putheader("Authorization", f"Token {token}")
        conn.endheaders()
        response = conn.getresponse()
        if response.status != 200:
            where = response.getheader("Location")
            raise OnlineError(
                f"{url}: the server answered {response.status} {response.reason}"
                + (f" (redirect to {where}: the rig token is not accepted there)" if where else "")
            )
        with open(tmp, "wb") as out:
            while chunk := response.read(1 << 16):
                out.write(chunk)
        os.replace(tmp, target)
    except (OSError, http.client.HTTPException) as exc:
        raise OnlineError(
            f"{url}: cannot download the model ({type(exc).__name__}: {exc})"
        ) from None
    finally:
        conn.close()
        tmp.unlink(missing_ok=True)
    return target


def load_online_model(source: str | Path, *, token: str | None = None, cache_dir=None):
    """A fitted decoder from a file path or a platform URL (see :func:`fetch_model`).

    Returns
    -------
    model : eeg.decoding.ErrPDecoder
        With ``metadata_`` (channel names, sampling rate, preprocessing).

    Raises
    ------
    OnlineError
        Bad URL or download; :class:`eeg.models.ModelError` for a bad model file.
    """
    from eeg.models import load_model

    text = str(source)
    if text.startswith(("http://", "https://")):
        cache_dir = cache_dir or Path(
            os.environ.get("ERRP_RIG_CACHE", Path.home() / ".cache" / "errp" / "models")
        )
        source = fetch_model(text, token=token, cache_dir=cache_dir)
    model = load_model(source)
    model.metadata_.setdefault("source", text)
    return model
