"""Find (or erase) a crowd worker's data: the participant key of a worker id.

Worker ids are stored only as HMAC keys, so a withdrawal or deletion request ("delete my
data", with the worker's Prolific or MTurk id) needs the key computed with the server's
secret::

    python manage.py study_participant_key --source prolific --worker-id 5f1a... [--study demo]
    python manage.py study_participant_key --source mturk --worker-id A1B2... --study demo --erase
"""

from django.core.management.base import BaseCommand, CommandError

from studies import services
from studies.keys import participant_key
from studies.models import Participant, Study


class Command(BaseCommand):
    help = "Print the participant key of a crowd worker id (and erase their data with --erase)."

    def add_arguments(self, parser):
        parser.add_argument("--source", choices=["prolific", "mturk"], required=True)
        parser.add_argument("--worker-id", required=True)
        parser.add_argument("--study", help="slug of the study (with --erase: required)")
        parser.add_argument("--erase", action="store_true", help="delete everything held")

    def handle(self, *args, source, worker_id, study, erase, **options):
        key = participant_key(source=source, worker_id=worker_id.strip())
        self.stdout.write(key)
        participants = Participant.objects.filter(key=key)
        if study:
            participants = participants.filter(study__slug=study)
        for participant in participants.select_related("study"):
            self.stdout.write(f"  found in study {participant.study.slug}")
        if erase:
            if not study:
                raise CommandError("--erase needs --study")
            try:
                study_obj = Study.objects.get(slug=study)
            except Study.DoesNotExist:
                raise CommandError(f"no study {study!r}") from None
            deleted = services.participant_erase(study=study_obj, key=key)
            self.stdout.write(f"erased {deleted} participant(s) from {study}")
