"""The job start form: every kind offered with its settings described and an example that
starts, and a refused start shown again with what was typed and why."""

import json

import pytest

pytestmark = pytest.mark.django_db


@pytest.fixture
def stored_sessions(db):
    """Two subjects x two games of stored recordings (rows only: validation reads no file)."""
    from recordings.models import Recording, Rig, Subject

    rig = Rig.objects.create(name="rig-a", token_hash="0" * 64)
    ids = []
    for code in ("S01", "S02"):
        subject = Subject.objects.create(code=code)
        for game in ("maze", "catch"):
            ids.append(
                Recording.objects.create(
                    rig=rig, subject=subject, game=game, file_format="fif",
                    original_name=f"{code}-{game}.fif", original=f"{code}-{game}.fif",
                    normalised=f"{code}-{game}-n.fif", size_bytes=1,
                    sha256=f"{code}{game}".ljust(64, "0"), sfreq=125.0, n_channels=16,
                    duration_s=60.0, n_markers=50, error_fraction=0.2,
                ).pk
            )  # fmt: skip
    return ids


def test_every_offered_kind_has_described_settings_and_an_example_that_validates(
    stored_sessions,
):
    from jobs.kinds import KINDS, validate_settings

    offered = [kind for kind in KINDS.values() if not kind.is_part]
    assert {k.name for k in offered} >= {"diagnostic", "decoder", "zeroshot", "rl", "reproduce"}
    for kind in offered:
        assert kind.settings, f"{kind.name}: no settings described"
        assert all(s.description for s in kind.settings), kind.name
        clean = validate_settings(kind.name, kind.example())
        documented = {s.name for s in kind.settings}
        added_by_validation = {"plan", "experiments"} if kind.name == "reproduce" else set()
        assert set(clean) - added_by_validation <= documented, (kind.name, set(clean))
        for setting in kind.settings:  # a default is what validate fills in when left out
            if setting.default is not None and setting.name in clean:
                without = {k: v for k, v in kind.example().items() if k != setting.name}
                assert validate_settings(kind.name, without)[setting.name] == setting.default, (
                    kind.name, setting.name,
                )  # fmt: skip


def test_the_subjectivity_example_is_one_game_of_two_subjects(stored_sessions):
    from jobs.kinds import KINDS
    from recordings.models import Recording

    ids = KINDS["subjectivity"].example()["recordings"]
    rows = Recording.objects.filter(pk__in=ids).values_list("game", "subject__code")
    assert len({g for g, _ in rows}) == 1 and len({s for _, s in rows}) == 2


def test_the_rl_settings_are_described_from_the_typed_settings():
    from jobs.kinds import KINDS
    from rl.settings import Settings

    (experiments,) = [s for s in KINDS["rl"].settings if s.name == "experiments"]
    nested = {s.name: s for s in experiments.nested}
    assert set(nested) == set(Settings.__dataclass_fields__)
    assert nested["max_episodes"].default == Settings().max_episodes
    assert "censored" in nested["max_episodes"].description  # the field's own docstring
    assert "``" not in nested["game"].description  # plain text, not reStructuredText


def test_the_page_starts_from_the_first_kinds_example(admin_client):
    from jobs.kinds import KINDS

    page = admin_client.get("/jobs/").content.decode()
    examples = json.loads(page.split('id="job-examples" type="application/json">')[1].split("<")[0])
    assert set(examples) == {name for name, kind in KINDS.items() if not kind.is_part}
    assert 'id="settings-reproduce"' in page and "quick plan" in page


def test_a_refused_start_keeps_the_kind_and_the_typed_settings(admin_client):
    from jobs.models import Job

    typed = '{"steps": 0, "seconds_per_step": 0.5}'
    response = admin_client.post("/jobs/start/", {"kind": "diagnostic", "settings": typed})
    assert response.status_code == 400
    page = response.content.decode()
    assert "settings.steps must be an integer in [1, 100000]" in page
    assert '<option value="diagnostic" selected>' in page
    assert "{&quot;steps&quot;: 0, &quot;seconds_per_step&quot;: 0.5}" in page  # as typed
    response = admin_client.post("/jobs/start/", {"kind": "diagnostic", "settings": "{oops"})
    assert response.status_code == 400 and "not valid JSON" in response.content.decode()
    assert "{oops" in response.content.decode()
    assert not Job.objects.exists()


def test_a_good_start_goes_to_the_job(admin_client, settings):
    from jobs.models import Job

    response = admin_client.post("/jobs/start/", {"kind": "diagnostic", "settings": '{"steps": 2}'})
    job = Job.objects.get()
    assert response.status_code == 302 and response["Location"] == f"/jobs/{job.pk}/"
    assert job.settings["steps"] == 2


def test_the_subjectivity_dashboards_example_starts_a_job(admin_client, stored_sessions):
    import html
    import re

    from jobs.kinds import validate_settings

    page = admin_client.get("/dashboards/subjectivity/").content.decode()
    shown = re.search(r'<code id="subjectivity-example">([^<]+)</code>', page).group(1)
    validate_settings("subjectivity", json.loads(html.unescape(shown)))  # raises if refused
