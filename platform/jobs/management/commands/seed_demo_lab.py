"""``manage.py seed_demo_lab``: on a platform with no sessions yet, queue the demo-lab job.

The job (run by a worker) simulates the default 5-subject cohort watching the three games and
the 12-subject cohort watching the Maze, stores every session through the same upload service
the rig API uses, and queues the zero-shot job (which carries the within-game decoder CV too)
over the first and the subjectivity job over the second, so a newcomer's first ``make run``
shows the decoding and subjectivity dashboards filling in. Does nothing when sessions exist or a demo job was queued before (``--force`` to queue one
anyway).
"""

from django.core.management.base import BaseCommand

from jobs.models import Job
from jobs.services import job_create
from recordings.selectors import recordings_exist


class Command(BaseCommand):
    help = __doc__

    def add_arguments(self, parser):
        parser.add_argument("--force", action="store_true")
        parser.add_argument("--actions", type=int, default=150, help="actions per session")

    def handle(self, *args, force: bool, actions: int, **options):
        if not force and (recordings_exist() or Job.objects.filter(kind="demo_lab").exists()):
            self.stdout.write("demo lab      already seeded")
            return
        job = job_create(kind="demo_lab", settings={"actions": actions})
        self.stdout.write(
            f"demo lab      seeding simulated sessions in job {job.pk} (/jobs/{job.pk}/)"
        )
