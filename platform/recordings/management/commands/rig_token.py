"""``manage.py rig_token NAME``: create a rig (or replace its token) and print the new token.

The token is printed once and stored only as a SHA-256 hash: keep it on the rig
(``errp upload --token ...``). Running the command again for the same rig revokes the old token.
"""

from django.core.management.base import BaseCommand

from recordings.services import rig_create_token


class Command(BaseCommand):
    help = __doc__

    def add_arguments(self, parser):
        parser.add_argument("name", help="the rig's name, e.g. 'bench-1'")

    def handle(self, *args, name: str, **options):
        rig, token = rig_create_token(name=name)
        self.stdout.write(token)
        self.stderr.write(
            f"Token for rig '{rig.name}' (shown once; the server keeps only its hash). "
            "An older token of this rig no longer works."
        )
