"""``manage.py job_queues``: each job queue and the pool size of its worker, one ``queue size``
a line. ``errp serve`` starts a worker for each line: the supervisor is told its queues."""

from django.core.management.base import BaseCommand

from jobs.broker import worker_pools


class Command(BaseCommand):
    help = __doc__
    requires_system_checks: list = []  # the supervisor asks at start: no URL imports

    def handle(self, *args, **options):
        for queue, size in worker_pools().items():
            self.stdout.write(f"{queue} {size}")
