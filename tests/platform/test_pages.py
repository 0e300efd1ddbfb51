"""The landing page, the staff login and the staff-only dashboards."""

import pytest
from django.contrib.auth import get_user_model
from django.core.management import call_command


def test_the_landing_page_says_what_errp_lab_is_and_links_the_way_in(client):
    response = client.get("/")
    assert response.status_code == 200
    html = response.content.decode()
    assert "error-related potential" in html
    for link in ('href="/study/demo/"', 'href="/accounts/login/"', 'href="/dashboards/"'):
        assert link in html


def test_static_files_are_served_without_debug(client, settings):
    assert settings.DEBUG is False
    response = client.get("/static/css/errp.css")
    assert response.status_code == 200


@pytest.mark.django_db
def test_dashboards_send_anonymous_visitors_to_the_login(client):
    response = client.get("/dashboards/")
    assert response.status_code == 302
    assert response["Location"].startswith("/accounts/login/?next=/dashboards/")


@pytest.mark.django_db
def test_dashboards_refuse_accounts_without_staff_rights(client):
    get_user_model().objects.create_user("participant", password="a-long-passphrase")
    client.login(username="participant", password="a-long-passphrase")
    response = client.get("/dashboards/")
    assert response.status_code == 302


@pytest.mark.django_db
def test_staff_see_the_platform_status(admin_client, settings):
    from errp.processes import free_port

    settings.REDIS_URL = f"redis://127.0.0.1:{free_port()}/0"
    response = admin_client.get("/dashboards/")
    assert response.status_code == 200
    html = response.content.decode()
    assert "Platform status" in html and "database" in html and "down" in html


@pytest.mark.django_db
def test_ensure_staff_creates_one_login_and_prints_it_again(capsys, settings):
    call_command("ensure_staff")
    first = capsys.readouterr().out
    assert "(new)" in first
    password = first.split("/")[1].split()[0]
    user = get_user_model().objects.get(username="staff")
    assert user.is_staff and user.is_superuser and user.check_password(password)

    call_command("ensure_staff")
    again = capsys.readouterr().out
    assert password in again and "(new)" not in again
    assert get_user_model().objects.filter(username="staff").count() == 1
    assert (settings.VAR_DIR / "staff-login.txt").stat().st_mode & 0o077 == 0

    user.set_password("changed-by-someone")
    user.save()
    call_command("ensure_staff")
    assert "password changed since" in capsys.readouterr().out
