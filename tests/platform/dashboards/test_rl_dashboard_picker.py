"""The RL dashboard shows the RL experiment job picked (``?job=``), another beside it
(``?compare=``), and the paper reproduction picked (``?reproduction=``)."""

import pytest
from django.utils import timezone

from jobs.models import Job

pytestmark = pytest.mark.django_db


def _experiment(label: str, median: float, queries: float) -> dict:
    ce = {"mean": median, "std": 1.0, "median": median}
    return {
        "summary": {
            "label": label, "feedback": "flip oracle", "n_runs": 3, "n_completed": 3,
            "complete_episode": ce, "queries": {"mean": queries}, "completion_rate": 1.0,
        },
        "success_rate_mean": [0.0, 0.5, 1.0], "success_rate_std": [0.0, 0.1, 0.0],
    }  # fmt: skip


def _rl_job(no_feedback: float, full_access: float) -> Job:
    experiments = [
        _experiment("no_feedback", no_feedback, 0),
        _experiment("full_access", full_access, 900),
    ]
    return Job.objects.create(
        kind="rl", status="succeeded", settings={}, result={"experiments": experiments},
        finished_at=timezone.now(),
    )  # fmt: skip


def test_the_rl_dashboard_picks_and_compares_experiment_jobs(admin_client):
    first, second = _rl_job(130, 100), _rl_job(150, 90)
    html = admin_client.get(f"/dashboards/rl/?job={first.pk}&compare={second.pk}").content.decode()
    assert f'From <a href="/jobs/{first.pk}/">' in html
    table = html.split('id="rl-comparison"')[1].split("</table>")[0]
    row = table.split("<td>no_feedback</td>")[1].split("</tr>")[0]
    assert "<td>130.000</td><td>150.000</td><td>20.000</td>" in row  # A, B, B - A medians
    assert admin_client.get("/dashboards/rl/", {"reproduction": str(first.pk)}).status_code == 404
    assert admin_client.get("/dashboards/rl/", {"compare": "nope"}).status_code == 404
    csv = admin_client.get(f"/dashboards/tables/rl-methods.csv?job={first.pk}").content.decode()
    assert "no_feedback" in csv and ",130" in csv
