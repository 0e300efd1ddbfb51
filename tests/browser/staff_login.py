"""Log a new staff account in through the real login form (the browser tests' one way in)."""

from __future__ import annotations

PASSWORD = "a-long-passphrase"


def log_in_as_staff(page, base_url: str, next_path: str = "", username: str = "staff-user"):
    """Create superuser ``username``, log it in through ``/accounts/login/`` and wait for the
    page it lands on (``next_path``, or the dashboards by default)."""
    from django.contrib.auth import get_user_model

    get_user_model().objects.create_superuser(username, password=PASSWORD)
    page.goto(f"{base_url}/accounts/login/" + (f"?next={next_path}" if next_path else ""))
    page.fill("input[name=username]", username)
    page.fill("input[name=password]", PASSWORD)
    page.get_by_role("button", name="Log in").click()
    page.wait_for_url(f"{base_url}{next_path or '/dashboards/'}")
