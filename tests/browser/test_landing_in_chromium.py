"""A newcomer's first minute, in real Chromium: landing page -> staff login -> dashboards."""

import pytest
from django.core.management import call_command


@pytest.mark.browser
@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_staff_reach_the_dashboards_from_the_landing_page(page, daphne_server, celery_worker):
    call_command("ensure_staff", username="labstaff")
    from django.conf import settings

    username, password = (settings.VAR_DIR / "staff-login.txt").read_text().split()

    page.goto(f"{daphne_server}/")
    assert page.locator("h1").inner_text() == "ErrP Lab"
    page.get_by_role("link", name="Dashboards").first.click()
    page.wait_for_url("**/accounts/login/?next=/dashboards/")
    page.fill("input[name=username]", username)
    page.fill("input[name=password]", password)
    page.get_by_role("button", name="Log in").click()
    page.wait_for_url(f"{daphne_server}/dashboards/")
    rows = page.locator("table.status tbody tr")
    parts = rows.locator("td:nth-child(1)").all_inner_texts()
    assert parts == ["database", "disk", "redis", "worker", "channel_layer", "web", "supervisor"]
    assert set(rows.locator("td:nth-child(2)").all_inner_texts()) == {"up"}
    assert "1 web process on" in rows.nth(5).inner_text()  # daphne_server beats in Redis
