"""``manage.py api_token USERNAME [--name TEXT]``: a new jobs-API token for a staff member.

The token is printed once and stored only as a SHA-256 hash. Use it as
``Authorization: Token <token>`` on ``/api/jobs/`` (the schema: ``/api/openapi.json``).
``--revoke PREFIX`` switches off that user's tokens starting with PREFIX instead.
"""

from django.contrib.auth import get_user_model
from django.core.management.base import BaseCommand, CommandError

from jobs.models import ApiToken
from jobs.services import api_token_create


class Command(BaseCommand):
    help = __doc__

    def add_arguments(self, parser):
        parser.add_argument("username", help="an active staff account")
        parser.add_argument("--name", default="API token", help="what the token is for")
        parser.add_argument("--revoke", metavar="PREFIX", help="revoke tokens with this prefix")

    def handle(self, *args, username: str, name: str, revoke: str | None, **options):
        user = get_user_model().objects.filter(username=username).first()
        if user is None:
            raise CommandError(f"no user {username!r}")
        if revoke:
            n = ApiToken.objects.filter(
                user=user, token_prefix__startswith=revoke[:8], active=True
            ).update(active=False)
            self.stderr.write(f"revoked {n} token(s) of {username} starting with {revoke!r}")
            return
        try:
            row, token = api_token_create(user=user, name=name)
        except ValueError as error:
            raise CommandError(str(error)) from None
        self.stdout.write(token)
        self.stderr.write(
            f"API token '{row.name}' for {username} (shown once; the server keeps only its "
            "hash). Send it as 'Authorization: Token <token>' to /api/jobs/."
        )
