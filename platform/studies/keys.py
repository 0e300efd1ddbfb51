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
