"""The OpenAPI document (``/api/openapi.json``) is valid OpenAPI 3.1, covers every JSON
endpoint, and every real response of every documented operation matches its schema: the
rig API, the participant API, the jobs API and the health check are driven here for real
(Django's test client), success and error cases alike."""

from __future__ import annotations

import json
import re
import zipfile

import jsonschema
import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.urls import URLPattern, URLResolver, get_resolver
from openapi_spec_validator import validate

pytestmark = pytest.mark.django_db


@pytest.fixture
def doc(client):
    response = client.get("/api/openapi.json")
    assert response.status_code == 200
    return response.json()


def _operation(doc, path: str, method: str) -> dict:
    """The documented operation whose path template matches ``path``."""
    if method in doc["paths"].get(path, {}):  # a literal path before any template
        return doc["paths"][path][method]
    for template, item in doc["paths"].items():
        literal = [re.escape(part) for part in re.split(r"\{[^}]+\}", template)]
        if re.fullmatch("[^/]+".join(literal), path) and method in item:
            return item[method]
    raise AssertionError(f"{method.upper()} {path} is not documented")


class Checked:
    """Every response seen, with the schema it was checked against (for the coverage test)."""

    def __init__(self, doc):
        self.doc = doc
        self.seen: set[tuple[str, str, str]] = set()

    def __call__(self, response, path: str, method: str):
        op = _operation(self.doc, path, method)
        status = str(response.status_code)
        assert status in op["responses"], f"{method.upper()} {path}: {status} not documented"
        content = op["responses"][status].get("content", {})
        if "application/json" in content:
            schema = {**content["application/json"]["schema"], "components": self.doc["components"]}
            body = json.loads(response.content)
            jsonschema.validate(body, schema, cls=jsonschema.Draft202012Validator)
        template = next(t for t, item in self.doc["paths"].items() if item.get(method) is op)
        self.seen.add((template, method, status))
        return response


@pytest.fixture
def check(doc):
    return Checked(doc)


def test_the_document_is_valid_openapi_3_1(doc):
    validate(doc)
    assert doc["openapi"] == "3.1.0"


def _api_routes(resolver=None, prefix="") -> list[str]:
    """Every route that answers JSON: the APIs, the health check and the staff pages' .json
    (exports are files, not endpoints, and stay out)."""
    out = []
    for entry in (resolver or get_resolver()).url_patterns:
        route = prefix + str(entry.pattern)
        if isinstance(entry, URLResolver):
            out += _api_routes(entry, route)
        elif isinstance(entry, URLPattern) and (
            "api/" in route
            or route == "healthz"
            or (route.endswith(".json") and "export" not in route)
        ):
            out.append("/" + re.sub(r"<(?:\w+:)?(\w+)>", r"{\1}", route))
    return out


def test_every_json_api_route_is_documented(doc):
    routes = set(_api_routes()) - {"/api/openapi.json"}
    assert routes, "no API routes found"
    assert routes <= set(doc["paths"]), routes - set(doc["paths"])


@pytest.fixture
def staff_token(django_user_model):
    from jobs.services import api_token_create

    user = django_user_model.objects.create_user("ana", password="x", is_staff=True)
    return api_token_create(user=user, name="notebook")[1]


def test_the_jobs_api_drives_a_job_and_matches_the_schema(client, check, staff_token):
    auth = {"HTTP_AUTHORIZATION": f"Token {staff_token}"}
    check(client.get("/api/jobs/"), "/api/jobs/", "get")  # 401
    check(client.get("/api/jobs/", HTTP_AUTHORIZATION="Token errpj_wrong"), "/api/jobs/", "get")
    body = {"kind": "diagnostic", "settings": {"steps": 2, "seconds_per_step": 0}}
    created = check(
        client.post("/api/jobs/", json.dumps(body), content_type="application/json", **auth),
        "/api/jobs/",
        "post",
    )
    assert created.status_code == 201
    job = created.json()
    assert job["status"] == "queued" and job["settings"]["steps"] == 2
    assert job["created_by"] == "ana" and job["files"] == []
    listed = check(client.get("/api/jobs/?kind=diagnostic", **auth), "/api/jobs/", "get").json()
    assert [j["id"] for j in listed["jobs"]] == [job["id"]]
    item = f"/api/jobs/{job['id']}/"
    assert check(client.get(item, **auth), item, "get").json()["id"] == job["id"]
    cancel = f"/api/jobs/{job['id']}/cancel"
    assert check(client.post(cancel, **auth), cancel, "post").status_code == 202
    missing = "/api/jobs/999999/"
    assert check(client.get(missing, **auth), missing, "get").status_code == 404
    file_path = f"/api/jobs/{job['id']}/files/none.txt"
    assert check(client.get(file_path, **auth), file_path, "get").status_code == 404
    for bad, field in (
        ({"kind": "nope"}, "kind"),
        ({"kind": "diagnostic", "settings": {"steps": 0}}, "settings.steps"),  # the field itself
        ({"kind": "diagnostic", "settings": []}, "settings"),
        ({"kind": "rl_run"}, "kind"),  # a part kind: started only by its parent
    ):
        response = check(
            client.post("/api/jobs/", json.dumps(bad), content_type="application/json", **auth),
            "/api/jobs/",
            "post",
        )
        assert response.status_code == 400 and response.json()["field"] == field, bad
    not_json = client.post("/api/jobs/", "{oops", content_type="application/json", **auth)
    assert check(not_json, "/api/jobs/", "post").json()["error"] == "bad_json"
    bad_limit = check(client.get("/api/jobs/?limit=0", **auth), "/api/jobs/", "get")
    assert bad_limit.json()["field"] == "limit"


def test_jobs_api_tokens_act_only_for_active_staff(client, django_user_model, staff_token):
    from jobs.models import ApiToken
    from recordings.services import rig_create_token

    auth = {"HTTP_AUTHORIZATION": f"Token {staff_token}"}
    assert client.get("/api/jobs/", **auth).status_code == 200
    _rig, rig_token = rig_create_token(name="rig-x")  # a rig's token drives no job
    assert client.get("/api/jobs/", HTTP_AUTHORIZATION=f"Token {rig_token}").status_code == 401
    django_user_model.objects.filter(username="ana").update(is_staff=False)
    assert client.get("/api/jobs/", **auth).status_code == 401
    django_user_model.objects.filter(username="ana").update(is_staff=True)
    ApiToken.objects.update(active=False)
    assert client.get("/api/jobs/", **auth).status_code == 401
    stored = ApiToken.objects.get()
    assert staff_token not in (stored.token_hash, stored.token_prefix)  # only a hash is kept
    # a logged-in staff session without a token is refused too: the API reads no cookie
    client.force_login(django_user_model.objects.get(username="ana"))
    assert client.post("/api/jobs/", "{}", content_type="application/json").status_code == 401


def test_the_rig_api_matches_the_schema(client, check, maze_fif, settings, tmp_path):
    from recordings.services import rig_create_token

    settings.MEDIA_ROOT = tmp_path / "media"
    _rig, token = rig_create_token(name="bench-1")
    auth = {"HTTP_AUTHORIZATION": f"Token {token}"}
    check(client.get("/api/recordings/"), "/api/recordings/", "get")  # 401
    upload = {
        "file": SimpleUploadedFile("s01_maze_raw.fif", maze_fif.read_bytes()),
        "subject": "S01",
        "game": "maze",
    }
    stored = check(client.post("/api/recordings/", upload, **auth), "/api/recordings/", "post")
    assert stored.status_code == 201
    again = {**upload, "file": SimpleUploadedFile("again_raw.fif", maze_fif.read_bytes())}
    duplicate = check(client.post("/api/recordings/", again, **auth), "/api/recordings/", "post")
    assert duplicate.status_code == 409
    junk = {**upload, "file": SimpleUploadedFile("junk_raw.fif", b"not a fif file at all")}
    refused = check(client.post("/api/recordings/", junk, **auth), "/api/recordings/", "post")
    assert refused.status_code in (400, 422)
    missing = {"file": upload["file"], "game": "maze"}
    check(client.post("/api/recordings/", missing, **auth), "/api/recordings/", "post")
    check(client.get("/api/recordings/", **auth), "/api/recordings/", "get")
    item = f"/api/recordings/{stored.json()['id']}/"
    check(client.get(item, **auth), item, "get")
    check(client.get("/api/recordings/999999/", **auth), "/api/recordings/999999/", "get")
    # the filters, the file, a refused filter, another method
    listed = check(client.get("/api/recordings/?task=maze&format=fif", **auth),
                   "/api/recordings/", "get")  # fmt: skip
    assert [r["id"] for r in listed.json()["recordings"]] == [stored.json()["id"]]
    bad = check(client.get("/api/recordings/?rig=bench-2", **auth), "/api/recordings/", "get")
    assert bad.status_code == 400 and bad.json()["field"] == "rig"
    file_url = f"{item}file"
    assert check(client.get(file_url, **auth), file_url, "get").status_code == 200
    assert check(client.post(item, **auth), item, "get").status_code == 405
    missing_file = "/api/recordings/999999/file"
    assert check(client.get(missing_file, **auth), missing_file, "get").status_code == 404
    # a copy of the session in another format: 409 naming the first
    from eeg.io import write_brainvision

    header = write_brainvision(tmp_path / "copy.vhdr", mne_read(maze_fif))
    archive = tmp_path / "copy.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for part in header.parent.glob("copy.*"):
            zf.write(part, part.name)
    copy = {**upload, "file": SimpleUploadedFile("copy.zip", archive.read_bytes())}
    copied = check(client.post("/api/recordings/", copy, **auth), "/api/recordings/", "post")
    assert copied.status_code == 409 and copied.json()["recording"] == stored.json()["id"]
    # a file without ErrP Lab markers: 400 with its events
    raw = mne_read(maze_fif)
    raw.set_annotations(None)
    raw.set_annotations(mne_annotations([5.0, 9.0], ["target", "standard"]))
    plain = tmp_path / "plain_raw.fif"
    raw.save(plain, verbose="error")
    unmarked = {"file": SimpleUploadedFile(plain.name, plain.read_bytes()), "subject": "S09"}
    asked = check(client.post("/api/recordings/", unmarked, **auth), "/api/recordings/", "post")
    assert asked.status_code == 400 and asked.json()["events"] == {"standard": 1, "target": 1}


def mne_read(path):
    import mne

    return mne.io.read_raw_fif(path, preload=True, verbose="error")


def mne_annotations(onsets, descriptions):
    import mne

    return mne.Annotations(onsets, [0.0] * len(onsets), descriptions)


def test_a_jobs_token_reads_recordings_by_the_schema(client, check, maze_fif, settings, tmp_path,
                                                     staff_token):  # fmt: skip
    from recordings.services import rig_create_token

    settings.MEDIA_ROOT = tmp_path / "media"
    rig = {"HTTP_AUTHORIZATION": f"Token {rig_create_token(name='bench-1')[1]}"}
    upload = {"file": SimpleUploadedFile("s01_maze_raw.fif", maze_fif.read_bytes()),
              "subject": "S01"}  # fmt: skip
    stored = client.post("/api/recordings/", upload, **rig).json()
    auth = {"HTTP_AUTHORIZATION": f"Token {staff_token}"}
    listed = check(client.get("/api/recordings/?subject=S01", **auth), "/api/recordings/", "get")
    assert [r["id"] for r in listed.json()["recordings"]] == [stored["id"]]
    item = f"/api/recordings/{stored['id']}/"
    assert check(client.get(item, **auth), item, "get").json()["simulated"] is True
    file_url = f"{item}file"
    assert check(client.get(file_url, **auth), file_url, "get").status_code == 200
    again = {**upload, "file": SimpleUploadedFile("s01_maze_raw.fif", maze_fif.read_bytes())}
    refused = check(client.post("/api/recordings/", again, **auth), "/api/recordings/", "post")
    assert refused.status_code == 403 and refused.json()["error"] == "read_only"


def test_the_token_apis_document_their_429(client, check, settings, redis_server):
    settings.API_RATE_LIMITS = {"token": (1, 10**6), "address": (100, 10**6)}
    for path in ("/api/recordings/", "/api/jobs/", "/api/recordings/1/", "/api/jobs/1/"):
        header = {"HTTP_AUTHORIZATION": f"Token made-up-{path}", "REMOTE_ADDR": "10.9.0.1"}
        client.get(path, **header)
        limited = check(client.get(path, **header), path, "get")
        assert limited.status_code == 429, path


@pytest.fixture
def maze_fif(tmp_path):
    from eeg.simulate import cohort, simulate_session

    path = tmp_path / "s01_maze_raw.fif"
    simulate_session(cohort()[0], "maze", 30, seed=3).save(path, verbose="error")
    return path


def test_the_participant_api_matches_the_schema(client, check, redis_server):
    from studies import ratelimit
    from studies.models import Study
    from studies.services import session_start

    ratelimit.reset()
    study = Study.objects.create(
        slug="api", title="API", intervals_s=[1.0], trials_per_instance=1,
        max_moves_per_trial=4, practice_moves=2, lead_in_s=0.5,
    )  # fmt: skip
    session, token = session_start(study=study, source="anonymous")
    auth = {"HTTP_AUTHORIZATION": f"Bearer {token}"}
    base = "/study/api/api/"
    check(client.get(base + "session"), base + "session", "get")  # 401
    state = check(client.get(base + "session", **auth), base + "session", "get").json()
    assert state["status"] and state["plan"]
    records = {
        "batch": 1,
        "records": [
            {
                "type": "move",
                "seq": 1,
                "phase": "practice",
                "instance": 0,
                "trial": 0,
                "move": 0,
                "onset": 1000.0,
                "response": "correct",
                "response_ts": 1300.0,
            }  # fmt: skip
        ],
    }
    ack = client.post(
        base + "records", json.dumps(records), content_type="application/json", **auth
    )
    assert check(ack, base + "records", "post").json()["acked"] == [1]
    bad = {"batch": 2, "records": [{"type": "move", "seq": "x"}]}
    refused = client.post(
        base + "records", json.dumps(bad), content_type="application/json", **auth
    )
    assert check(refused, base + "records", "post").status_code == 400
    text = client.post(base + "records", "hello", content_type="text/plain", **auth)
    assert check(text, base + "records", "post").status_code == 415
    early = check(client.post(base + "complete", **auth), base + "complete", "post")
    assert early.status_code == 409 and early.json()["error"] == "incomplete"
    ratelimit.reset()


def test_the_staff_pages_json_matches_the_schema(admin_client, client, check, small_study):
    from jobs.models import Job

    job = Job.objects.create(kind="diagnostic", settings={"steps": 1})
    path = f"/jobs/{job.pk}.json"
    assert check(admin_client.get(path), path, "get").json()["id"] == job.pk
    assert check(client.get(path), path, "get").status_code == 302
    live = f"/staff/studies/{small_study.slug}/live.json"
    assert check(admin_client.get(live), live, "get").json()["completed"] == 0
    check(admin_client.get("/jobs/workers.json"), "/jobs/workers.json", "get")


@pytest.fixture
def small_study(db):
    from studies.models import Study

    return Study.objects.create(slug="live", title="Live", intervals_s=[1.0])


def test_the_health_check_matches_the_schema(client, check):
    response = check(client.get("/healthz"), "/healthz", "get")
    assert response.status_code in (200, 503)
