"""The RL dashboard shows the RL experiment job picked (``?job=``), another beside it
(``?compare=``), and the paper reproduction picked (``?reproduction=``)."""

import pytest
from django.utils import timezone

from jobs.models import Job

pytestmark = pytest.mark.django_db


def _experiment(label: str, median: float, queries: float, protocol: str = "errp-lab") -> dict:
    ce = {
        "mean": median,
        "std": 1.0,
        "median": median,
        "median_low": median - 10,
        "median_high": median + 12,
    }
    return {
        "settings": {"method": label, "protocol": protocol, "success_window": 32},
        "summary": {
            "label": label, "feedback": "flip oracle", "n_runs": 3, "n_completed": 3,
            "complete_episode": ce, "queries": {"mean": queries}, "completion_rate": 1.0,
        },
        "success_rate_mean": [0.0, 0.5, 1.0], "success_rate_std": [0.0, 0.1, 0.0],
        "queries": [queries - 30, queries, queries + 30],
    }  # fmt: skip


def _rl_job(no_feedback: float, full_access: float, protocol: str = "errp-lab", seeds=3) -> Job:
    experiments = [
        _experiment("no_feedback", no_feedback, 0, protocol),
        _experiment("full_access", full_access, 900, protocol),
    ]
    settings = {"experiments": [e["settings"] for e in experiments], "n_seeds": seeds}
    return Job.objects.create(
        kind="rl", status="succeeded", settings=settings, result={"experiments": experiments},
        finished_at=timezone.now(),
    )  # fmt: skip


def test_the_rl_dashboard_picks_and_compares_experiment_jobs(admin_client):
    first, second = _rl_job(130, 100), _rl_job(150, 90)
    html = admin_client.get(f"/dashboards/rl/?job={first.pk}&compare={second.pk}").content.decode()
    assert f'From <a href="/jobs/{first.pk}/">' in html
    table = html.split('id="rl-comparison"')[1].split("</table>")[0]
    row = table.split("<td>no_feedback</td>")[1].split("</tr>")[0]
    cells = '<td class="num">130.000</td><td class="num">150.000</td><td class="num">20.000</td>'
    assert cells in row  # A, B, B - A medians
    header = table.split("</thead>")[0]
    assert '<th colspan="3">complete episode (median)</th>' in header  # a label, not a key
    assert "complete_episode_median" not in header
    assert admin_client.get("/dashboards/rl/", {"reproduction": str(first.pk)}).status_code == 404
    assert admin_client.get("/dashboards/rl/", {"compare": "nope"}).status_code == 404
    csv = admin_client.get(f"/dashboards/tables/rl-methods.csv?job={first.pk}").content.decode()
    assert "no_feedback" in csv and ",130" in csv


def test_without_compare_nothing_is_compared_not_even_with_the_newest(admin_client):
    first, _newest = _rl_job(130, 100), _rl_job(150, 90)
    html = admin_client.get(f"/dashboards/rl/?job={first.pk}").content.decode()
    assert 'id="rl-comparison"' not in html and 'id="settings-diff"' not in html
    itself = admin_client.get(f"/dashboards/rl/?job={first.pk}&compare={first.pk}")
    html = itself.content.decode()
    assert 'id="rl-comparison"' not in html and 'id="compare-same"' in html


def test_the_settings_diff_names_what_differs_in_words(admin_client):
    first = _rl_job(130, 100, protocol="errp-lab", seeds=3)
    second = _rl_job(150, 90, protocol="authors", seeds=5)
    html = admin_client.get(f"/dashboards/rl/?job={first.pk}&compare={second.pk}").content.decode()
    diff = html.split('id="settings-diff"')[1].split("</table>")[0]
    rows = {
        r.split('data-key="')[1].split('"')[0]: r for r in diff.split("<tr")[2:] if "data-key" in r
    }
    assert set(rows) == {"n_seeds", "experiments[0].protocol", "experiments[1].protocol"}
    assert "<td>seeds</td><td>3</td><td>5</td>" in rows["n_seeds"]
    assert "<td>experiment 1 · protocol</td><td>errp-lab</td><td>authors</td>" in diff
    same = html.split('id="settings-diff"')[1].split("</p>")[0]
    assert "experiment 1 · method" in same and "success window (episodes)" in same


def test_the_success_curve_says_why_it_starts_late_and_the_table_has_intervals(admin_client):
    job = _rl_job(130, 100, protocol="authors")
    html = admin_client.get(f"/dashboards/rl/?job={job.pk}").content.decode()
    note = html.split('id="window-note"')[1].split("</figcaption>")[0]
    assert "last 32 episodes" in note and "0 until episode 32" in note
    assert "success rate (last 32 episodes)" in html
    row = html.split('data-method="no_feedback"')[1].split("</tr>")[0]
    assert '<td class="median">130 [120, 142]</td>' in row  # the KM median and its interval
    # queries 870, 900, 930: t(0.975, 2) * 30 / sqrt(3) = 74.5
    full = html.split('data-method="full_access"')[1].split("</tr>")[0]
    assert '<td class="queries">900 [825, 975]</td>' in full
    lab = _rl_job(130, 100, protocol="errp-lab")
    note = admin_client.get(f"/dashboards/rl/?job={lab.pk}").content.decode()
    assert "wins so far ÷ 32" in note.split('id="window-note"')[1].split("</figcaption>")[0]
