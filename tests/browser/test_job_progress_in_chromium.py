"""Staff watch a job's progress live in the browser (Channels over the Redis layer)."""

import pytest

from jobs.services import job_create
from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def _log_in(page, base_url: str) -> None:
    log_in_as_staff(page, base_url, username="watcher")


def test_progress_bar_moves_live_and_the_result_appears(page, daphne_server, celery_worker):
    _log_in(page, daphne_server)
    job = job_create(kind="diagnostic", settings={"steps": 40, "seconds_per_step": 0.1})
    page.goto(f"{daphne_server}/jobs/{job.pk}/")
    # Only the WebSocket updates the bar: an intermediate value proves live delivery.
    page.wait_for_function(
        "() => { const v = document.getElementById('job-progress').value; return v > 0 && v < 1 }",
        timeout=30_000,
    )
    assert "step" in page.locator("#job-message").inner_text()
    page.wait_for_selector("#job-result-view", timeout=30_000)  # the result, rendered
    assert page.locator("#job-status").inner_text() == "succeeded"
    summary = page.locator("#job-result-view table").first.inner_text()
    assert "steps" in summary and "40" in summary
    assert '"steps": 40' in page.locator("#job-result").text_content()  # the raw JSON, folded


def test_the_job_socket_refuses_anonymous_visitors(page, daphne_server, celery_worker):
    job = job_create(kind="diagnostic", settings={"steps": 1, "seconds_per_step": 0})
    page.goto(f"{daphne_server}/")
    ws_url = daphne_server.replace("http", "ws") + f"/ws/jobs/{job.pk}/"
    code = page.evaluate(
        """(url) => new Promise((resolve) => {
             const socket = new WebSocket(url);
             socket.onmessage = () => resolve('message');
             socket.onclose = (event) => resolve(event.code);
           })""",
        ws_url,
    )
    assert code != "message"
