"""``platform/`` is a plain folder: the standard library's ``platform`` must win everywhere."""

import platform
import sysconfig
from pathlib import Path

import pytest

STDLIB = Path(sysconfig.get_paths()["stdlib"]).resolve()


def _is_stdlib(module_file: str | None) -> bool:
    return module_file is not None and Path(module_file).resolve().parent == STDLIB


def test_the_platform_folder_is_not_a_package():
    from errp.paths import PLATFORM_DIR

    assert PLATFORM_DIR.is_dir()
    assert not (PLATFORM_DIR / "__init__.py").exists()


def test_platform_system_works_inside_django(settings):
    # settings fixture: Django is configured and the platform apps are importable.
    import config  # noqa: F401 - the platform's own package, from platform/

    assert _is_stdlib(platform.__file__)
    assert platform.system() in {"Linux", "Darwin", "Windows"}


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_platform_system_works_inside_a_celery_worker(celery_worker):
    from jobs.tasks import ping

    answer = ping.delay("stdlib-check").get(timeout=20)
    assert answer["nonce"] == "stdlib-check"
    assert answer["platform_system"] == platform.system()
    assert _is_stdlib(answer["platform_module"])


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_platform_system_works_inside_the_asgi_server(daphne_server):
    import json
    import urllib.request

    from errp.testing import staff_session_cookie

    request = urllib.request.Request(
        f"{daphne_server}/healthz?roundtrip=0", headers={"Cookie": staff_session_cookie()}
    )
    with urllib.request.urlopen(request, timeout=20) as response:  # the details are staff's
        runtime = json.load(response)["runtime"]
    assert runtime["server"] == "asgi"
    assert runtime["platform_system"] == platform.system()
    assert _is_stdlib(runtime["platform_module"])
