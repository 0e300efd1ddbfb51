"""Who is calling the recordings API: a rig (``Authorization: Token <token>``) or staff."""

from __future__ import annotations

from dataclasses import dataclass

from recordings.models import Rig
from recordings.services import rig_authenticate


@dataclass(frozen=True)
class Caller:
    rig: Rig | None = None
    user: object | None = None

    @property
    def is_staff(self) -> bool:
        return bool(self.user is not None and self.user.is_staff)


def api_caller(request) -> Caller | None:
    """The rig of a valid token, a logged-in staff user, or None (refuse)."""
    header = request.headers.get("Authorization", "")
    if header:
        scheme, _, token = header.partition(" ")
        if scheme.lower() != "token" or not token.strip():
            return None
        rig = rig_authenticate(token=token.strip())
        return Caller(rig=rig) if rig else None
    user = getattr(request, "user", None)
    if user is not None and user.is_authenticated and user.is_staff:
        return Caller(user=user)
    return None
