"""``manage.py ensure_staff``: make sure a staff login exists and say what it is.

On first run it creates the superuser ``staff`` (or ``--username``) with a random password
and keeps that password in ``var/staff-login.txt`` (mode 0600), so later runs of ``make run``
can print it again. If someone changed the password since, it says so instead of printing a
stale one.
"""

from __future__ import annotations

import os
import secrets

from django.conf import settings
from django.contrib.auth import get_user_model
from django.core.management.base import BaseCommand


class Command(BaseCommand):
    help = __doc__

    def add_arguments(self, parser):
        parser.add_argument("--username", default="staff")

    def handle(self, *args, username: str, **options):
        users = get_user_model()
        login_file = settings.VAR_DIR / "staff-login.txt"
        user = users.objects.filter(username=username).first()
        if user is None:
            password = secrets.token_urlsafe(12)
            users.objects.create_superuser(username=username, email="", password=password)
            fd = os.open(login_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w") as handle:
                handle.write(f"{username}\n{password}\n")
            self.stdout.write(f"staff login     {username} / {password}  (new)")
            return
        remembered = login_file.read_text().split() if login_file.exists() else []
        if (
            len(remembered) == 2
            and remembered[0] == username
            and user.check_password(remembered[1])
        ):
            self.stdout.write(f"staff login     {username} / {remembered[1]}")
        else:
            self.stdout.write(
                f"staff login     {username} (password changed since it was created; "
                f"reset it with: python manage.py changepassword {username})"
            )
