"""Rate limits count the real client behind a trusted proxy, and only behind one: an
``X-Forwarded-For`` from anyone else is ignored (a client could write anything there)."""

from __future__ import annotations

from django.test import RequestFactory

from core.clients import client_address


def _request(remote: str, forwarded: str | None = None):
    extra = {"REMOTE_ADDR": remote}
    if forwarded is not None:
        extra["HTTP_X_FORWARDED_FOR"] = forwarded
    return RequestFactory().get("/study/demo/", **extra)


def test_without_trusted_proxies_the_header_is_ignored(settings):
    settings.TRUSTED_PROXIES = []
    assert client_address(_request("203.0.113.9", "198.51.100.1")) == "203.0.113.9"


def test_behind_a_trusted_proxy_the_last_untrusted_hop_is_the_client(settings):
    settings.TRUSTED_PROXIES = ["127.0.0.1", "10.0.0.0/8"]
    # the client forged "1.2.3.4"; nginx (10.0.0.5) appended the real address
    request = _request("127.0.0.1", "1.2.3.4, 198.51.100.7, 10.0.0.5")
    assert client_address(request) == "198.51.100.7"
    assert client_address(_request("127.0.0.1")) == "127.0.0.1"  # no header: the proxy
    assert client_address(_request("127.0.0.1", "not-an-address")) == "127.0.0.1"


def test_a_client_that_is_not_a_proxy_cannot_choose_its_bucket(settings):
    settings.TRUSTED_PROXIES = ["127.0.0.1"]
    assert client_address(_request("198.51.100.7", "127.0.0.1, 5.6.7.8")) == "198.51.100.7"
