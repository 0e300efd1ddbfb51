"""Who is calling the recordings API: a rig (``Authorization: Token <rig token>``), a
notebook with a jobs-API token (``Authorization: Token errp_...``: read only, with its staff
user's rights), or a logged-in staff member."""

from __future__ import annotations

from dataclasses import dataclass

from core.api_edge import authorization
from recordings.models import Rig
from recordings.services import rig_authenticate


@dataclass(frozen=True)
class Caller:
    rig: Rig | None = None
    user: object | None = None
    jobs_token: bool = False
    """The user came with a jobs-API token: it reads recordings, it does not upload."""

    @property
    def is_staff(self) -> bool:
        return bool(self.user is not None and self.user.is_staff)


def api_caller(request) -> Caller | None:
    """The rig of a valid rig token, the staff user of a valid jobs-API token, a logged-in
    staff user, or None (refuse). A header that is present but wrong is refused, whatever
    session the request also carries."""
    header = authorization(request)  # the header only, never the query string
    if header is not None:
        scheme, token = header.scheme, header.token
        if scheme not in ("token", "bearer") or not token:
            return None
        from jobs.services import API_TOKEN_PREFIX, api_token_user

        if token.startswith(API_TOKEN_PREFIX):
            user = api_token_user(token=token)
            return Caller(user=user, jobs_token=True) if user is not None else None
        if scheme != "token":
            return None
        rig = rig_authenticate(token=token)
        return Caller(rig=rig) if rig else None
    user = getattr(request, "user", None)
    if user is not None and user.is_authenticated and user.is_staff:
        return Caller(user=user)
    return None
