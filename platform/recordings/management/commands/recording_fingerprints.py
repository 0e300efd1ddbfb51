"""``manage.py recording_fingerprints``: compute the session fingerprint (and provenance) of
recordings stored before uploads computed them, then list the stored copies of one session.

Uploads refuse a second copy of a session in any format (:mod:`recordings.fingerprint`);
recordings stored earlier may hold copies (the FIF and the BrainVision file of one session).
Decoder and zero-shot jobs refuse such pairs, and compute missing fingerprints of their own
recordings when they are started; this command does it for all at once and names the pairs,
so a lab can keep one of each.
"""

from django.core.management.base import BaseCommand

from recordings.models import Recording
from recordings.selectors import overlapping_recordings
from recordings.services import recordings_fingerprint_missing


class Command(BaseCommand):
    help = __doc__

    def handle(self, *args, **options):
        missing = Recording.objects.filter(fingerprint="").count()
        unreadable = recordings_fingerprint_missing()
        self.stdout.write(f"fingerprints computed: {missing - len(unreadable)}")
        if unreadable:
            self.stderr.write(f"unreadable (no fingerprint): {', '.join(map(str, unreadable))}")
        pairs = overlapping_recordings(Recording.objects.values_list("pk", flat=True))
        for first, copy in pairs:
            self.stdout.write(
                f"recording {copy.pk} ({copy.original_name}) is a copy of recording "
                f"{first.pk} ({first.original_name})"
            )
        self.stdout.write(f"copies of a session stored: {len(pairs)}")
