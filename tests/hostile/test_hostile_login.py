"""Credential guessing: staff passwords (django-axes, ``core.staff_login``) and API tokens
(``core.ratelimit``), against a real platform where the server matters (Daphne: the login's
CSRF form and cookies) and Django's test client where the variants need another address.

Every attack comes with the variants a guesser tries next (other names from one address,
one name from many addresses, forged ``X-Forwarded-For``, case and width variants of the
name, another login form, other tokens), and each test checks the status, the page's text
and what the database holds.
"""

from __future__ import annotations

import http.client
import re
from datetime import timedelta
from urllib.parse import urlencode

import pytest

PASSWORD = "a-long-passphrase"
LOGIN = "/accounts/login/"


@pytest.fixture
def staff(transactional_db, redis_server, settings):
    from django.contrib.auth import get_user_model

    from core import ratelimit

    ratelimit.reset()
    settings.AXES_FAILURE_LIMIT = 10  # the default, whatever the environment says
    yield get_user_model().objects.create_user("staff", password=PASSWORD, is_staff=True)
    ratelimit.reset()


def _failures(username: str | None = None, address: str | None = None) -> int:
    from axes.models import AccessAttempt
    from django.db.models import Sum

    attempts = AccessAttempt.objects.all()
    if username is not None:
        attempts = attempts.filter(username=username)
    if address is not None:
        attempts = attempts.filter(ip_address=address)
    return attempts.aggregate(n=Sum("failures_since_start"))["n"] or 0


def _login(client, username: str, password: str, address: str = "10.0.0.1", path=LOGIN, **extra):
    return client.post(
        path, {"username": username, "password": password}, REMOTE_ADDR=address, **extra
    )


def _assert_locked(answer) -> None:
    text = answer.content.decode()
    assert answer.status_code == 429, (answer.status_code, text[:300])
    assert int(answer["Retry-After"]) == 15 * 60
    assert "Too many failed logins" in text and "try again in 15 minutes" in text
    assert "sessionid" not in answer.cookies or not answer.cookies["sessionid"].value


def _assert_logged_in(answer) -> None:
    assert answer.status_code == 302 and answer["Location"] == "/dashboards/", answer
    assert answer.cookies["sessionid"].value


# ------------------------------------------------------------------ the real server
class _Browser:
    """The login form as a browser uses it over HTTP: cookie jar, CSRF token, no redirects."""

    def __init__(self, base: str) -> None:
        self.host, port = base.removeprefix("http://").split(":")
        self.port = int(port)
        self.cookies: dict[str, str] = {}

    def request(self, method: str, path: str, form: dict | None = None):
        connection = http.client.HTTPConnection(self.host, self.port, timeout=60)
        headers = {"Cookie": "; ".join(f"{k}={v}" for k, v in self.cookies.items())}
        body = b""
        if form is not None:
            body = urlencode(form).encode()
            headers["Content-Type"] = "application/x-www-form-urlencoded"
        try:
            connection.request(method, path, body=body, headers=headers)
            reply = connection.getresponse()
            for name, value in reply.getheaders():
                if name.lower() == "set-cookie":
                    key, _, rest = value.partition("=")
                    self.cookies[key] = rest.split(";")[0]
            return reply.status, dict(reply.getheaders()), reply.read().decode()
        finally:
            connection.close()

    def log_in(self, username: str, password: str):
        _, _, page = self.request("GET", LOGIN)
        token = re.search(r'name="csrfmiddlewaretoken" value="([^"]+)"', page)[1]
        return self.request(
            "POST", LOGIN, {"username": username, "password": password,
                            "csrfmiddlewaretoken": token},
        )  # fmt: skip


@pytest.mark.integration
def test_thirty_wrong_passwords_in_a_row_are_throttled_and_the_right_one_then_fails(
    daphne_server, staff
):
    browser = _Browser(daphne_server)
    statuses = [browser.log_in("staff", f"guess-{n}")[0] for n in range(30)]
    assert statuses[:9] == [200] * 9  # the form again, "did not match"
    assert statuses[9:] == [429] * 21  # the tenth failure locks
    status, headers, page = browser.log_in("staff", PASSWORD)
    assert status == 429 and "Too many failed logins" in page
    assert int(headers["Retry-After"]) == 15 * 60
    assert "sessionid" not in browser.cookies  # not logged in
    status, _, _ = browser.request("GET", "/dashboards/")
    assert status == 302  # still sent to the login page
    assert _failures(username="staff") >= 10


# ------------------------------------------------------------------ the variants
def test_other_names_from_one_address_lock_the_address_not_the_account(client, staff):
    for n in range(10):
        assert _login(client, f"user{n}", "x").status_code == (200 if n < 9 else 429)
    _assert_locked(_login(client, "staff", PASSWORD))  # the right password, same address
    _assert_logged_in(_login(client, "staff", PASSWORD, address="10.0.0.2"))
    assert _failures(address="10.0.0.1") >= 10 and _failures(username="staff") == 0


def test_one_name_from_many_addresses_locks_the_account(client, staff):
    for n in range(10):
        _login(client, "staff", "wrong", address=f"192.0.2.{n + 1}")
    _assert_locked(_login(client, "staff", PASSWORD, address="198.51.100.7"))
    assert _failures(username="staff") >= 10
    _assert_logged_in(_login_other_user(client, address="198.51.100.8"))  # others still can


def _login_other_user(client, address: str):
    from django.contrib.auth import get_user_model

    get_user_model().objects.create_user("colleague", password=PASSWORD, is_staff=True)
    return _login(client, "colleague", PASSWORD, address=address)


def test_forged_forwarded_for_headers_do_not_make_new_addresses(client, settings, staff):
    for n in range(10):
        _login(
            client, f"name{n}", "x", address="203.0.113.5",
            HTTP_X_FORWARDED_FOR=f"198.18.0.{n}, 10.9.9.{n}", HTTP_X_REAL_IP=f"198.19.0.{n}",
        )  # fmt: skip
    _assert_locked(
        _login(client, "staff", PASSWORD, address="203.0.113.5", HTTP_X_FORWARDED_FOR="1.2.3.4")
    )
    assert _failures(address="203.0.113.5") >= 10
    # Behind a configured proxy, its X-Forwarded-For does name the client: the room behind
    # the proxy is not locked out by one guesser.
    settings.TRUSTED_PROXIES = ["203.0.113.5"]
    _assert_logged_in(
        _login(client, "staff", PASSWORD, address="203.0.113.5", HTTP_X_FORWARDED_FOR="1.2.3.4")
    )


def test_new_ipv6_addresses_in_one_64_are_one_address(client, staff):
    for n in range(10):
        _login(client, f"name{n}", "x", address=f"2001:db8:7:7::{n + 1:x}")
    _assert_locked(_login(client, "staff", PASSWORD, address="2001:db8:7:7:ffff:1:2:3"))
    _assert_logged_in(_login(client, "staff", PASSWORD, address="2001:db8:7:8::1"))


@pytest.mark.parametrize(
    "variants",
    [
        ["Staff", "STAFF", "sTaFf", " staff", "staff "],
        ["\uff53\uff54\uff41\uff46\uff46", "\uff33\uff34\uff21\uff26\uff26"],  # full-width
        ["\u017ftaff", "STAFF\u3000"],  # long s, ideographic space
    ],
    ids=["case and spaces", "full-width", "look-alikes"],
)
def test_spelling_variants_of_the_name_count_as_the_name(client, staff, variants):
    for n in range(10):
        _login(client, variants[n % len(variants)], "x", address=f"192.0.2.{n + 1}")
    _assert_locked(_login(client, "staff", PASSWORD, address="192.0.2.200"))


def test_a_right_password_resets_the_count_and_the_lock_ends_after_the_cool_off(client, staff):
    from axes.models import AccessAttempt
    from django.utils import timezone

    for _ in range(9):
        assert _login(client, "staff", "wrong").status_code == 200
    _assert_logged_in(_login(client, "staff", PASSWORD))
    assert _failures(username="staff") == 0  # reset on success
    client.logout()
    for _ in range(9):
        assert _login(client, "staff", "wrong").status_code == 200  # not locked: counted anew
    assert _login(client, "staff", "wrong").status_code == 429
    _assert_locked(_login(client, "staff", PASSWORD))
    AccessAttempt.objects.update(attempt_time=timezone.now() - timedelta(minutes=16))
    _assert_logged_in(_login(client, "staff", PASSWORD))


def test_the_admin_login_form_is_throttled_by_the_same_counts(client, staff):
    staff.is_superuser = True
    staff.save()
    for _ in range(10):
        _login(client, "staff", "wrong", path="/admin/login/")
    _assert_locked(_login(client, "staff", PASSWORD, path="/admin/login/"))
    _assert_locked(_login(client, "staff", PASSWORD))  # and the staff login too


# ------------------------------------------------------------------ API tokens
@pytest.mark.parametrize("path", ["/api/recordings/", "/api/jobs/"])
def test_token_apis_answer_429_per_token_and_per_address(client, settings, staff, path):
    # windows far longer than the test: a fixed window's boundary never falls inside it
    settings.API_RATE_LIMITS = {"token": (3, 10**6), "address": (6, 10**6)}
    spellings = ["Token made-up", "token  made-up", "Bearer made-up ", "TOKEN made-up"]
    statuses = [
        client.get(path, HTTP_AUTHORIZATION=header, REMOTE_ADDR="10.1.0.1").status_code
        for header in spellings  # one token, however the header is spelt
    ]
    assert statuses[:3] == [401] * 3 and statuses[3] == 429
    same = {"HTTP_AUTHORIZATION": "Token made-up", "REMOTE_ADDR": "10.1.0.1"}
    limited = client.get(path, **same)
    assert limited.json()["error"] == "rate_limited"
    assert limited.json()["retry_after"] == int(limited["Retry-After"]) >= 1
    # another token from the same address: its own count, until the address's limit
    fresh = [
        client.get(path, HTTP_AUTHORIZATION=f"Token t{n}", REMOTE_ADDR="10.1.0.1").status_code
        for n in range(3)
    ]
    assert (
        fresh[-1] == 429 and "address" in client.get(path, REMOTE_ADDR="10.1.0.1").json()["detail"]
    )
    # a forged X-Forwarded-For is no new address; another real address is
    forged = client.get(
        path, HTTP_AUTHORIZATION="Token t9", REMOTE_ADDR="10.1.0.1", HTTP_X_FORWARDED_FOR="8.8.8.8"
    )
    assert forged.status_code == 429
    other = client.get(path, HTTP_AUTHORIZATION="Token t9", REMOTE_ADDR="10.1.0.2")
    assert other.status_code == 401  # counted apart, and answered by the API itself
    # IPv6: a new address per request from one /64 is one address
    rotating = [
        client.get(path, HTTP_AUTHORIZATION=f"Token v{n}", REMOTE_ADDR=f"2001:db8::{n + 1:x}")
        for n in range(7)
    ]
    assert [r.status_code for r in rotating] == [401] * 6 + [429]
