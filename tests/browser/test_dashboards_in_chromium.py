"""The decoding and RL dashboards in real Chromium at 1400 px and 390 px (issue 25): nothing
wider than the window (tables scroll within their box, and at 1400 px they fit it), no text
under 11 px (HTML and the charts' SVG as drawn, no chart text cut off at its edge), and the
numbers a person reads equal to the job's stored result. Screenshots go to
``$ERRP_SCREENSHOTS`` or ``var/screenshots/dashboards`` (git-ignored)."""

from __future__ import annotations

import copy
import os
from pathlib import Path

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.utils import timezone

from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]

ROOT = Path(__file__).resolve().parents[2]
WIDTHS = (1400, 390)

MEASURE = """
() => {
  const small = [], cut = [], wide = [], unfit = [];
  const width = document.documentElement.clientWidth;
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  while (walker.nextNode()) {
    const node = walker.currentNode, el = node.parentElement;
    if (!el || !node.textContent.trim() || el.closest('title, option, script, style')) continue;
    if (!el.getClientRects().length) continue;  // not drawn (a closed <details>, hidden)
    const style = getComputedStyle(el);
    if (style.visibility === 'hidden') continue;
    let size = parseFloat(style.fontSize);
    if (el instanceof SVGElement) {  // drawn at the chart's scale
      const m = el.getScreenCTM();
      size *= Math.hypot(m.a, m.b);
    }
    if (size < 10.95) small.push(`${el.tagName} "${node.textContent.trim().slice(0, 30)}" ${size.toFixed(1)}px`);
  }
  for (const svg of document.querySelectorAll('svg')) {
    const box = svg.getBoundingClientRect();
    for (const text of svg.querySelectorAll('text')) {
      const r = text.getBoundingClientRect();
      if (r.width && (r.right > box.right + 1 || r.left < box.left - 1)) cut.push(text.textContent.slice(0, 40));
    }
  }
  for (const el of document.querySelectorAll('body *')) {
    const r = el.getBoundingClientRect();
    if (r.right > width + 0.5 && !el.closest('.table-scroll, .dash-chart')) {
      wide.push(`${el.tagName}#${el.id}.${el.className} right=${Math.round(r.right)}`);
    }
  }
  for (const box of document.querySelectorAll('.table-scroll')) {
    if (box.scrollWidth > box.clientWidth + 1) unfit.push(`${box.firstElementChild.id} ${box.scrollWidth}/${box.clientWidth}`);
  }
  return {
    overflow: document.documentElement.scrollWidth - document.documentElement.clientWidth,
    small, cut, wide: wide.slice(0, 8), unfit,
  };
}
"""


def _screens() -> Path:
    folder = Path(os.environ.get("ERRP_SCREENSHOTS") or ROOT / "var" / "screenshots" / "dashboards")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _check(page, name: str, width: int, within: str | None = None) -> None:
    """The layout checks; ``within``: only that part of the page (the rest is another's)."""
    measured = page.evaluate(MEASURE)
    page.screenshot(path=str(_screens() / f"{name}-{width}.png"), full_page=True)
    if within is None:
        assert measured["overflow"] <= 0, (name, width, measured["wide"])
    else:
        box = page.locator(within).bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= width + 0.5, (name, width, box)
        prefix = f"{page.locator(within).evaluate('el => el.id')}"
        assert prefix  # the part exists
    assert measured["small"] == [], (name, width)
    assert measured["cut"] == [], (name, width)
    if width >= 1400:  # at a desktop width every table fits without scrolling
        assert measured["unfit"] == [], (name, width)


def _not_queued():
    """``job_create`` without its broker message: a Celery worker this process started for
    another module (a session fixture) would take the job first, without this test's media."""
    from unittest import mock

    return mock.patch("jobs.services.job_enqueue")


def _decoder_job(tmp_path):
    from eeg.simulate import cohort, simulate_session
    from jobs.services import job_create
    from jobs.tasks import run_job
    from recordings.services import recording_upload

    ids = []
    for index in (0, 1):
        subject = cohort(5)[index]
        for game in ("maze", "catch"):
            path = tmp_path / f"{subject.subject_id}_{game}_raw.fif"
            simulate_session(subject, game, 50, seed=index + len(game), pause=2.0).save(
                path, verbose="error"
            )
            upload = SimpleUploadedFile(path.name, path.read_bytes())
            code = subject.subject_id
            ids.append(recording_upload(upload=upload, subject_code=code, game=game).pk)
    with _not_queued():  # run below, in this process: never by a worker of another module
        job = job_create(kind="decoder", settings={"recordings": ids, "n_splits": 3})
    run_job.run(job.pk)  # the task's body, in this process
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    return job


def _variant(job, **settings):
    """Another finished decoder job: other settings, every AUC 0.05 lower."""
    from jobs.models import Job

    result = copy.deepcopy(job.result)
    for game in result["within_game"]["summary"].values():
        game["auc"]["mean"] -= 0.05
    return Job.objects.create(
        kind="decoder", status="succeeded", settings={**job.settings, **settings}, result=result,
        finished_at=timezone.now(),
    )  # fmt: skip


def _rl_job(medians: tuple[float, float], protocol: str):
    from jobs.models import Job

    experiments = []
    for label, median, queries in (("no_feedback", medians[0], 0), ("robust", medians[1], 400)):
        experiments.append(
            {
                "settings": {"method": label, "protocol": protocol, "success_window": 32},
                "summary": {
                    "label": label, "feedback": "simulated subject", "n_runs": 4,
                    "n_completed": 4, "completion_rate": 1.0, "queries": {"mean": queries},
                    "complete_episode": {"mean": median, "std": 9.0, "median": median,
                                         "median_low": median - 8, "median_high": median + 11},
                },
                "success_rate_mean": [0.0] * 31 + [min(1.0, i / 60) for i in range(1, 120)],
                "success_rate_std": [0.0] * 31 + [0.1] * 119,
                "queries": [queries - 20, queries, queries + 5, queries + 15],
            }
        )  # fmt: skip
    settings = {"experiments": [e["settings"] for e in experiments], "n_seeds": 4}
    return Job.objects.create(
        kind="rl", status="succeeded", settings=settings, result={"experiments": experiments},
        finished_at=timezone.now(),
    )  # fmt: skip


def test_decoding_and_rl_dashboards_fit_both_widths_and_show_the_stored_numbers(
    page, daphne_server, tmp_path, settings
):
    settings.MEDIA_ROOT = tmp_path / "media"
    job = _decoder_job(tmp_path)
    other = _variant(job, n_splits=5, classifier="lr", band=[1.0, 10.0])
    rl_a, rl_b = _rl_job((180, 80), "authors"), _rl_job((170, 95), "errp-lab")
    from jobs.services import job_create
    from jobs.tasks import run_job

    with _not_queued():  # run below, in this process: never by a worker of another module
        zero = job_create(kind="zeroshot", settings={"recordings": job.settings["recordings"]})
    run_job.run(zero.pk)  # the task's body, in this process
    zero.refresh_from_db()
    assert zero.status == "succeeded", zero.error
    log_in_as_staff(page, daphne_server, "/dashboards/decoding/", "dashboards-staff")
    result = job.result

    for width in WIDTHS:
        page.set_viewport_size({"width": width, "height": 900})

        page.goto(f"{daphne_server}/dashboards/decoding/?job={job.pk}")
        assert page.locator("#decoding-comparison").count() == 0  # no ?compare=: none
        assert page.locator("#cv-heading").inner_text().startswith("3-fold cross-validation")
        for game, summary in result["within_game"]["summary"].items():
            row = page.locator(f'#decoding-summary tr[data-game="{game}"]')
            auc = summary["auc"]
            assert row.locator("td.auc").inner_text() == f"{auc['mean']:.2f} ± {auc['std']:.2f}"
            figure = result["figures"][game]
            low, high = figure["auc"]["low"], figure["auc"]["high"]
            assert row.locator("td.interval").inner_text().startswith(f"[{low:.2f}, {high:.2f}]")
            section = page.locator(f"#figures-{game}")
            assert section.locator("svg").count() == 3  # ROC, confusion, waveform
            c = figure["confusion"]
            counts = section.locator(".counts").inner_text()
            assert counts.startswith(f"{c['tp']} errors decoded as errors, {c['fn']} missed")
            wave = figure["waveform"]
            assert section.locator(".wave-n").inner_text() == (
                f"n = {wave['n_error']} error and {wave['n_correct']} correct epochs, 2 subjects"
            )
        _check(page, "decoding", width)

        page.goto(f"{daphne_server}/dashboards/decoding/?job={job.pk}&compare={other.pk}")
        diff = page.locator("#settings-diff")
        keys = diff.locator("tr[data-key]").evaluate_all("rows => rows.map(r => r.dataset.key)")
        assert {"n_splits", "classifier", "band"} <= set(keys)
        folds = diff.locator('tr[data-key="n_splits"]').inner_text().split("\t")
        assert folds == ["cross-validation folds", "3", "5"]
        maze = page.locator("#decoding-comparison tbody tr", has_text="maze")
        assert maze.locator("td").nth(3).inner_text() == "-0.050"  # B - A of the Maze AUC
        assert page.locator("#zero-shot-comparison").count() == 0  # decoder jobs: no matrix
        _check(page, "decoding-compare", width)

        page.goto(f"{daphne_server}/dashboards/rl/?job={rl_a.pk}&compare={rl_b.pk}")
        assert "0 until episode 32" in page.locator("#window-note").inner_text()
        assert page.locator('tr[data-method="robust"] td.median').inner_text() == "80 [72, 91]"
        _check(page, "rl-compare", width)

        page.goto(f"{daphne_server}/dashboards/")
        _check(page, "index", width)

        page.goto(f"{daphne_server}/dashboards/decoding/?job={zero.pk}")
        assert page.locator("#cv-heading").inner_text().startswith("10-fold")  # its default
        assert page.locator("#zero-shot tbody tr").count() == 2  # catch -> maze, maze -> catch
        _check(page, "zero-shot", width)

        page.goto(f"{daphne_server}/jobs/{job.pk}/")
        assert page.locator("#decoder-figures svg").count() == 3 * 2
        settings_row = page.locator("#decoder-settings tr", has_text="cross-validation folds")
        assert settings_row.locator("td").inner_text() == "3"
        _check(page, "decoder-job", width, within="#decoder-figures")


def test_the_subjectivity_dashboard_fits_both_widths(page, daphne_server, tmp_path, settings):
    from eeg.simulate import cohort12, simulate_session
    from jobs.models import Job
    from jobs.services import job_create
    from jobs.tasks import run_job
    from recordings.services import recording_upload

    settings.MEDIA_ROOT = tmp_path / "media"
    ids = []
    for index, subject in enumerate(cohort12()[:3]):
        path = tmp_path / f"{subject.subject_id}_maze_raw.fif"
        simulate_session(subject, "maze", 60, seed=40 + index, pause=2.0).save(
            path, verbose="error"
        )
        upload = SimpleUploadedFile(path.name, path.read_bytes())
        ids.append(recording_upload(upload=upload, subject_code=subject.subject_id, game="maze").pk)
    with _not_queued():  # run below, in this process: never by a worker of another module
        job = job_create(kind="subjectivity", settings={"recordings": ids, "n_splits": 3})
    run_job.run(job.pk)  # the task's body, in this process
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    other = Job.objects.create(
        kind="subjectivity", status="succeeded", settings={**job.settings, "n_splits": 4},
        result=job.result, finished_at=timezone.now(),
    )  # fmt: skip
    log_in_as_staff(page, daphne_server, "/dashboards/subjectivity/", "subjectivity-staff")
    per_subject = job.result["analyses"]["experiment1"]["per_subject"]
    for width in WIDTHS:
        page.set_viewport_size({"width": width, "height": 900})
        page.goto(f"{daphne_server}/dashboards/subjectivity/?job={job.pk}&compare={other.pk}")
        folds = page.locator('#settings-diff tr[data-key="n_splits"]').inner_text().split("\t")
        assert folds == ["cross-validation folds", "3", "4"]
        for subject, values in per_subject.items():
            row = page.locator("#subjects-table tbody tr", has_text=subject).first
            errp = values["errp"]
            expected = f"{errp['mean']:.2f} ± {errp['std']:.2f}"
            assert row.locator("td").nth(1).inner_text().startswith(expected)
        _check(page, "subjectivity-compare", width)
