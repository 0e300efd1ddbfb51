"""The jobs list and a job's page, as a researcher uses them: when each job started and how
long it took, who started it, filters, "run again with these settings", and a result shown
as tables, curves and figures rather than a JSON dump."""

import json
from datetime import timedelta

import pytest
from django.core.files.base import ContentFile
from django.utils import timezone

pytestmark = pytest.mark.django_db


@pytest.fixture
def jobs(django_user_model):
    from jobs.models import Job

    alice = django_user_model.objects.create_user("alice", password="x", is_staff=True)
    bob = django_user_model.objects.create_user("bob", password="x", is_staff=True)
    now = timezone.now()
    done = Job.objects.create(
        kind="diagnostic", status="succeeded", settings={"steps": 3, "seconds_per_step": 0.0},
        created_by=alice, started_at=now - timedelta(seconds=95), finished_at=now,
        result={
            "steps": 3, "note": "fine",
            "per_subject": {"S01": {"auc": 0.91, "n": 120}, "S02": {"auc": 0.84, "n": 118}},
            "curve": [0.0, 0.1, 0.2, 0.35, 0.5, 0.6, 0.7, 0.8, 0.9],
            "rows": [{"method": "full_access", "median": 97}, {"method": "primary_20", "median": 61}],
        },
    )  # fmt: skip
    failed = Job.objects.create(kind="decoder", status="failed", created_by=bob, settings={})
    reproduce = Job.objects.create(
        kind="reproduce", status="succeeded", created_by=bob,
        settings={"quick": True, "protocol": "authors", "plan": {"n_seeds": 3}, "experiments": []},
    )  # fmt: skip
    return {"done": done, "failed": failed, "reproduce": reproduce}


def test_the_list_shows_start_time_duration_and_who_started_each_job(admin_client, jobs):
    page = admin_client.get("/jobs/").content.decode()
    row = page.split(f'href="/jobs/{jobs["done"].pk}/"')[1].split("</tr>")[0]
    assert "1 min 35 s" in row and "alice" in row
    assert timezone.localtime(jobs["done"].started_at).strftime("%H:%M:%S") in row
    assert f'?rerun={jobs["done"].pk}"' in row


def test_filters_narrow_the_list_by_kind_status_and_starter(admin_client, jobs):
    def listed(query):
        page = admin_client.get(f"/jobs/{query}").content.decode()
        table = page.split('id="jobs-table"')[1].split("</table>")[0]
        return {pk for name, job in jobs.items() if f'href="/jobs/{(pk := job.pk)}/"' in table}

    every = {j.pk for j in jobs.values()}
    assert listed("") == every
    assert listed("?kind=decoder") == {jobs["failed"].pk}
    assert listed("?status=succeeded") == {jobs["done"].pk, jobs["reproduce"].pk}
    assert listed("?by=bob&status=succeeded") == {jobs["reproduce"].pk}
    assert listed("?by=nobody") == set()
    assert listed("?kind=<script>&status=bogus") == every  # not a choice: ignored, not an error
    assert "No job matches these filters." in admin_client.get("/jobs/?by=nobody").content.decode()


def test_run_again_fills_the_form_with_the_jobs_kind_and_given_settings(admin_client, jobs):
    from jobs.kinds import validate_settings

    page = admin_client.get(f"/jobs/?rerun={jobs['reproduce'].pk}").content.decode()
    assert '<option value="reproduce" selected>' in page
    assert 'id="rerun-of"' in page
    typed = page.split('id="job-settings" rows="8">')[1].split("</textarea>")[0]
    import html

    settings = json.loads(html.unescape(typed))
    assert settings == {"quick": True, "protocol": "authors"}  # what validation added is left out
    validate_settings("reproduce", settings)  # and it starts as it is
    assert admin_client.get("/jobs/?rerun=999999").status_code == 404
    assert admin_client.get("/jobs/?rerun=abc").status_code == 404


def test_a_jobs_page_renders_its_result_as_tables_and_curves(admin_client, jobs):
    page = admin_client.get(f"/jobs/{jobs['done'].pk}/").content.decode()
    view = page.split('id="job-result-view"')[1].split("<summary>Raw result")[0]
    assert "<caption>summary</caption>" in view and "<td>fine</td>" in view
    assert "<caption>per_subject</caption>" in view  # one row per subject, a column per metric
    assert "<th>auc</th>" in view and "<td>0.91</td>" in view and "<td>S02</td>" in view
    assert "<caption>rows</caption>" in view and "<td>primary_20</td>" in view
    assert "<svg" in view  # the curve, drawn
    assert 'id="job-result"' in page  # the raw JSON is still there, folded
    assert "took 1 min 35 s" in page and 'id="job-rerun"' in page


def test_a_jobs_figures_show_inline_and_every_file_is_listed_with_its_size(admin_client, jobs):
    from jobs.models import JobArtifact

    job = jobs["done"]
    svg = b'<svg xmlns="http://www.w3.org/2000/svg" width="4" height="4"></svg>'
    for name, data in (("fig_curves.svg", svg), ("report.md", b"# report\n" * 200)):
        artifact = JobArtifact(job=job, name=name)
        artifact.file.save(name, ContentFile(data), save=True)
    page = admin_client.get(f"/jobs/{job.pk}/").content.decode()
    assert f'<img src="/jobs/{job.pk}/files/fig_curves.svg"' in page
    assert f'<img src="/jobs/{job.pk}/files/report.md"' not in page
    files = page.split('id="job-files"')[1].split("</table>")[0]
    assert "report.md" in files and "1.8 kB" in files


def test_duration_reads_like_a_person_would_say_it():
    from jobs.templatetags.job_format import duration, file_size

    assert duration(None) == "—" and duration(4.24) == "4.2 s" and duration(42) == "42 s"
    assert duration(95) == "1 min 35 s" and duration(3725) == "1 h 02 min"
    assert file_size(None) == "—" and file_size(512) == "512 B" and file_size(1800) == "1.8 kB"


def test_a_jobs_page_says_what_happened_to_its_attempts(admin_client, jobs):
    from jobs.models import Job

    quiet = admin_client.get(f"/jobs/{jobs['done'].pk}/").content.decode()
    assert 'id="job-history"' not in quiet  # nothing happened: nothing to say
    Job.objects.filter(pk=jobs["done"].pk).update(
        attempts=2,
        history="2026-12-23 10:00:00 UTC: the platform stopped while it ran (no worker runs "
        "its task): attempt 1 given up, queued again\n"
        "2026-12-23 10:01:00 UTC: attempt 2 started on host:42\n",
    )
    page = admin_client.get(f"/jobs/{jobs['done'].pk}/").content.decode()
    history = page.split('id="job-history"')[1].split("</pre>")[0]
    assert "the platform stopped while it ran" in history and "attempt 2 started" in history


def test_cancel_asks_for_confirmation_and_a_post_without_it_cancels_nothing(admin_client):
    from jobs.models import Job

    job = Job.objects.create(kind="diagnostic", status="queued", settings={"steps": 3})
    page = admin_client.get(f"/jobs/{job.pk}/").content.decode()
    confirm = page.split('id="cancel-job"', 1)[1].split("</details>", 1)[0]
    assert "<summary>Cancel job…</summary>" in confirm
    assert 'name="confirm" value="yes"' in confirm and f"Yes, cancel job {job.pk}" in confirm
    for stray in ({}, {"confirm": "no"}, {"confirm": "YES "}, {"confirm": ""}):
        response = admin_client.post(f"/jobs/{job.pk}/cancel/", stray)
        assert response.status_code == 302
        job.refresh_from_db()
        assert job.status == "queued", stray
    assert "was not cancelled" in admin_client.get(f"/jobs/{job.pk}/").content.decode()
    admin_client.post(f"/jobs/{job.pk}/cancel/", {"confirm": "yes"})
    job.refresh_from_db()
    assert job.status == "cancelled"


def test_wide_result_tables_scroll_within_their_box(admin_client, jobs):
    page = admin_client.get(f"/jobs/{jobs['done'].pk}/").content.decode()
    tables = page.count('<table class="status result-table">')
    assert (
        tables
        and page.count('<div class="table-scroll"><table class="status result-table">') == tables
    )
