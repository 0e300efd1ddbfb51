"""Participant keys and bearer tokens: what stands in for identities.

A crowd worker id is never stored. The participant key is ``HMAC-SHA256(secret, source + ":" +
worker id)`` with the server's secret (``settings.STUDIES_KEY_SECRET``), so the same worker
gets the same key again (and cannot take a study twice) while the key alone does not reveal the
id. Staff who must find a worker's data (a deletion request) compute the key with
``manage.py study_participant_key``.

A session's bearer token is random; only its SHA-256 is stored.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets

from django.conf import settings


def participant_key(*, source: str, worker_id: str) -> str:
    """HMAC-SHA256 (hex) of a crowd-platform id under the server's secret."""
    message = f"{source}:{worker_id}".encode()
    return hmac.new(settings.STUDIES_KEY_SECRET.encode(), message, hashlib.sha256).hexdigest()


def new_token() -> tuple[str, str]:
    """A fresh bearer token and the hash to store: ``(token, sha256_hex)``."""
    token = secrets.token_urlsafe(32)
    return token, token_hash(token)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


_CODE_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I: read off a screen


def resume_code(session_public_id) -> str:
    """The code that lets a participant continue their session on another device, e.g.
    ``K7QH-2M9D``: shown on their study page, derived (HMAC under the server's secret) from
    the session, so it is stored nowhere and cannot be guessed from a worker id."""
    digest = hmac.new(
        settings.STUDIES_KEY_SECRET.encode(), f"resume:{session_public_id}".encode(), hashlib.sha256
    ).digest()
    letters = "".join(_CODE_ALPHABET[b % len(_CODE_ALPHABET)] for b in digest[:8])
    return f"{letters[:4]}-{letters[4:]}"


def resume_code_matches(session_public_id, typed: str) -> bool:
    """Whether ``typed`` is the session's resume code (case, spaces and dashes ignored)."""
    clean = "".join(ch for ch in (typed or "").upper() if ch.isalnum())
    return hmac.compare_digest(clean, resume_code(session_public_id).replace("-", ""))
