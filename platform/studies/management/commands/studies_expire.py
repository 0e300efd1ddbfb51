"""Mark in-progress sessions abandoned once their study's resume window has passed (the
participant pages and the API also do it lazily, one session at a time)."""

from django.core.management.base import BaseCommand

from studies.services import sessions_expire_stale


class Command(BaseCommand):
    help = "Mark stale in-progress study sessions abandoned."

    def handle(self, *args, **options):
        self.stdout.write(f"{sessions_expire_stale()} session(s) marked abandoned")
