"""Job settings from a jobs-API token, against a real platform (Daphne on the test database):
every setting is bounded, no setting names a file, folder or URL of the server, and the
answer is a 400 that names the field, with nothing stored.

Each cause comes with the variants a caller tries next: a huge number as an integer, a
string, a float, a nested list, past any integer range, not finite; a server path absolute,
relative with ``..``, from ``~``, as a ``file://`` URL, in Windows syntax, as a plain file
name where a path is taken, as a field name; nesting and lengths no job needs.
"""

from __future__ import annotations

import http.client
import json
from urllib.parse import urlsplit

import pytest

pytestmark = [pytest.mark.integration]

SMALL_RL = {
    "protocol": "authors", "method": "full_access", "seeds": [0], "max_episodes": 5,
    "feedback": {"kind": "flip_oracle", "accuracy": 0.8},
}  # fmt: skip


@pytest.fixture
def post(transactional_db, daphne_server):
    """``post(body) -> (status, answer)``: a POST to ``/api/jobs/`` with a real token; at
    the end, no job was stored by any of them."""
    from django.contrib.auth import get_user_model

    from jobs.models import Job
    from jobs.services import api_token_create

    user = get_user_model().objects.create_user("analyst", is_staff=True)
    _, token = api_token_create(user=user, name="hostile settings")
    address = urlsplit(daphne_server)
    before = Job.objects.count()

    def send(body, *, raw: bytes | None = None) -> tuple[int, dict]:
        data = raw if raw is not None else json.dumps(body).encode()
        connection = http.client.HTTPConnection(address.hostname, address.port, timeout=30)
        try:
            connection.request(
                "POST", "/api/jobs/", body=data,
                headers={"Authorization": f"Token {token}", "Content-Type": "application/json"},
            )  # fmt: skip
            answer = connection.getresponse()
            return answer.status, json.loads(answer.read() or b"{}")
        finally:
            connection.close()

    yield send
    assert Job.objects.count() == before  # nothing stored, nothing queued


def _refused(post, kind: str, settings: dict, field: str, text: str = "") -> dict:
    status, answer = post({"kind": kind, "settings": settings})
    assert status == 400, answer
    assert answer["error"] == "invalid_settings" and answer["field"] == field, answer
    assert field in answer["message"] and text in answer["message"], answer
    return answer


def _rl(**fields) -> dict:
    return {"experiments": [{**SMALL_RL, **fields}]}


@pytest.mark.parametrize(
    "value",
    [10**9, "1000000000", 1e9, [[1e9]], 10**30, {"n": 10**9}],
    ids=["integer", "string", "float", "nested-list", "past-any-range", "object"],
)
def test_a_huge_episode_count_is_refused_in_every_form(post, value):
    _refused(post, "rl", _rl(max_episodes=value), "settings.experiments[0].max_episodes")


@pytest.mark.parametrize(
    ("value", "field"),
    [
        (list(range(5000)), "settings.experiments[0].seeds"),
        ("100000", "settings.experiments[0].seeds"),
        (1e5, "settings.experiments[0].seeds"),
        ([[0, 1], [2]], "settings.experiments[0].seeds[0]"),
        ([2**40], "settings.experiments[0].seeds[0]"),
    ],
    ids=["100k-list", "string", "float", "nested-list", "seed-past-range"],
)
def test_a_huge_seed_count_is_refused_in_every_form(post, value, field):
    _refused(post, "rl", _rl(seeds=value), field)


def test_many_experiments_of_many_seeds_are_refused_as_a_whole(post):
    experiment = {**SMALL_RL, "seeds": list(range(100))}
    answer = _refused(post, "rl", {"experiments": [experiment] * 11}, "settings.experiments")
    assert "1100 runs" in answer["message"]


@pytest.mark.parametrize(
    ("agent", "hidden", "field"),
    [
        ("bdqn", [100_000, 100_000], "settings.experiments[0].bdqn.hidden[0]"),
        ("bdqn", ["100000"], "settings.experiments[0].bdqn.hidden[0]"),
        ("authors", [1e5], "settings.experiments[0].authors.hidden[0]"),
        ("shaping", [64] * 50, "settings.experiments[0].shaping.hidden"),
        ("bdqn", 100_000, "settings.experiments[0].bdqn.hidden"),
    ],
    ids=["wide-layers", "string", "float", "deep-network", "not-a-list"],
)
def test_a_huge_network_is_refused(post, agent, hidden, field):
    protocol = "authors" if agent == "authors" else "errp-lab"
    experiment = {**SMALL_RL, "protocol": protocol, agent: {"hidden": hidden}}
    _refused(post, "rl", {"experiments": [experiment]}, field)


@pytest.mark.parametrize(
    "session_path",
    [
        "/etc/passwd",
        "../../var/secret_key",
        "~/.ssh/id_rsa",
        "file:///etc/passwd",
        "var/secret_key",
        "C:\\Windows\\win.ini",
        "\\\\server\\share\\labels.json",
        "labels.json",  # no separator, but still a file of the server's working folder
    ],
)
def test_a_session_path_is_refused_whatever_its_syntax(post, session_path):
    feedback = {"kind": "stored_session", "session_path": session_path}
    answer = _refused(
        post, "rl", _rl(feedback=feedback), "settings.experiments[0].feedback.session_path"
    )
    assert "passwd" not in answer["message"] and "secret" not in answer["message"]


@pytest.mark.parametrize(
    ("kind", "settings", "field"),
    [
        ("rl", _rl(name="/etc/passwd"), "settings.experiments[0].name"),
        (
            "rl",
            _rl(env_kwargs={"layout": "../../etc/passwd"}),
            "settings.experiments[0].env_kwargs.layout",
        ),
        ("reproduce", {"subjects": ["../S01"]}, "settings.subjects[0]"),
        (
            "reproduce",
            {"overrides": {"feedback": {"session_path": "/etc/shadow"}}},
            "settings.overrides.feedback.session_path",
        ),
        ("diagnostic", {"steps": "file:///etc/passwd"}, "settings.steps"),
    ],
    ids=["name", "env-kwargs", "subject", "reproduce-overrides", "number-field"],
)
def test_a_path_in_any_other_setting_is_refused(post, kind, settings, field):
    _refused(post, kind, settings, field, "never names a file, folder or URL")


def test_a_path_as_a_field_name_is_refused(post):
    _refused(post, "rl", _rl(env_kwargs={"/etc/passwd": 1}), "settings.experiments[0].env_kwargs")


@pytest.mark.parametrize(
    ("kind", "settings", "field"),
    [
        ("diagnostic", {"steps": 10**9}, "settings.steps"),
        ("diagnostic", {"steps": "10"}, "settings.steps"),
        ("diagnostic", {"steps": 100_000, "seconds_per_step": 60}, "settings.seconds_per_step"),
        ("diagnostic", {"seconds_per_step": 1e308}, "settings.seconds_per_step"),
        ("reproduce", {"n_seeds": 100_000}, "settings.n_seeds"),
        ("reproduce", {"max_episodes": 1e9}, "settings.max_episodes"),
        ("reproduce", {"overrides": {"max_episodes": 10**9}}, "settings.overrides.max_episodes"),
        ("reproduce", {"decoding_folds": [[5]]}, "settings.decoding_folds"),
        ("reproduce", {"calibration": [0.8] * 100}, "settings.calibration"),
        ("demo_lab", {"actions": 10**9}, "settings.actions"),
        ("decoder", {"recordings": list(range(1, 5000))}, "settings.recordings"),
        ("zeroshot", {"recordings": "1,2,3"}, "settings.recordings"),
    ],
    ids=[
        "steps", "steps-string", "duration", "step-seconds", "reproduce-seeds",
        "reproduce-episodes-float", "reproduce-override", "folds-nested", "calibration-list",
        "demo-actions", "decoder-recordings", "zeroshot-recordings",
    ],
)  # fmt: skip
def test_every_kind_bounds_its_settings(post, kind, settings, field):
    _refused(post, kind, settings, field)


@pytest.mark.parametrize(
    "raw",
    [
        b'{"kind": "rl", "settings": {"experiments": [{"max_episodes": NaN}]}}',
        b'{"kind": "rl", "settings": {"experiments": [{"feedback": {"accuracy": Infinity}}]}}',
        b'{"kind": "diagnostic", "settings": {"seconds_per_step": -Infinity}}',
    ],
    ids=["nan", "infinity", "minus-infinity"],
)
def test_numbers_that_are_not_finite_are_refused(post, raw):
    status, answer = post(None, raw=raw)
    assert status == 400 and answer["error"] == "invalid_settings", answer
    assert answer["field"].startswith("settings."), answer


@pytest.mark.parametrize(
    "raw",
    [
        b'{"kind": "rl", "settings": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
        b'{"kind": "diagnostic", "settings": {"steps": 1' + b"0" * 100_000 + b"}}",
        b'{"kind": "diagnostic", "settings": {"steps": "\\ud800"}}',
    ],
    ids=["nested-100k-deep", "100k-digit-number", "lone-surrogate"],
)
def test_a_body_no_parser_should_hold_is_a_json_error_not_a_crash(post, raw):
    status, answer = post(None, raw=raw)
    assert status == 400 and answer["error"] in ("bad_json", "invalid_settings"), answer


def test_settings_nested_deeper_than_any_job_needs_are_refused(post):
    deep: list = [1]
    for _ in range(12):
        deep = [deep]
    status, answer = post({"kind": "rl", "settings": _rl(env_kwargs={"start": deep})})
    assert status == 400 and answer["error"] == "invalid_settings", answer
    assert answer["field"].startswith("settings.experiments[0].env_kwargs.start[0]"), answer
    assert "nested deeper than 6 levels" in answer["message"]


def test_a_small_job_within_every_bound_is_still_accepted(post):
    """The bounds leave real work alone: the same request within them is created (and
    cancelled at once, so the fixture's count of stored jobs holds)."""
    from jobs.models import Job
    from jobs.services import job_cancel

    status, answer = post({"kind": "diagnostic", "settings": {"steps": 2}})
    assert status == 201, answer
    job = Job.objects.get(pk=answer["id"])
    job_cancel(job=job)
    job.delete()
