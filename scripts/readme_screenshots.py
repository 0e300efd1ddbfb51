"""Screenshots of ErrP Lab's main pages for the README's "A first look" (docs/screenshots/).

What it does: starts a throw-away platform exactly as the browser tests do (errp.testing's
fixtures: a private Redis, a fresh test database, Daphne on a loopback port and the Debian
Chromium under Playwright), puts data in it with the tests' own helpers (one simulated Maze
session uploaded through the upload service, two decoder jobs as in
tests/browser/test_dashboards_in_chromium.py, a two-pace study with one live and one pilot
session as in tests/browser/test_study_staff_pages_in_chromium.py), logs a staff user in
through the real login form and saves one picture per page, 1400 px wide, of the top of the
page (the window's height, not the whole page). Each PNG is reduced to at most 256 colours
(Pillow) so that it stays small enough to keep in git; the size of each is printed.

Nothing of the platform's own var/ folder, database or Redis is touched: the run is a pytest
session of this one file (with the project's pytest settings), and everything it starts is
stopped at the end.

Usage::

    .venv/bin/python scripts/readme_screenshots.py               # all pages -> docs/screenshots/
    .venv/bin/python scripts/readme_screenshots.py --out /tmp/s  # elsewhere
    .venv/bin/python scripts/readme_screenshots.py --no-jobs     # skip the decoder job (slow)
    .venv/bin/python scripts/readme_screenshots.py --height 1100 # a taller window

Pictures: recordings, session (averages; spectrum and scalp map; raw page at 20 s with a
1-40 Hz filter; channel quality: one picture each, the part scrolled to the window's top),
upload, jobs, decoding (a job; its figures; two jobs compared with the settings diff),
study-list, study-dashboard (pilot sessions included), study-builder (the form with the
preview; the playable trial). The whole run takes about two minutes on two busy cores, most
of it the decoder job (run in this process); ``--no-jobs`` leaves the decoding pictures out.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT_ENV = "ERRP_README_SCREENSHOTS"
HEIGHT_ENV = "ERRP_README_SCREENSHOT_HEIGHT"
JOBS_ENV = "ERRP_README_SCREENSHOT_JOBS"
WIDTH = 1400

try:  # collected by pytest (main() below): the platform's fixtures need the test database
    import pytest

    pytestmark = [pytest.mark.browser, pytest.mark.integration,
                  pytest.mark.django_db(transaction=True)]  # fmt: skip
except ImportError:  # pragma: no cover
    pass


def _save(page, name: str) -> None:
    """One screenshot of the window, reduced to 256 colours; prints its size."""
    from PIL import Image

    folder = Path(os.environ[OUT_ENV])
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.png"
    page.wait_for_load_state("load")
    page.wait_for_timeout(300)  # the pages' own scripts draw their figures
    page.screenshot(path=str(path), full_page=False)
    image = Image.open(path).convert("RGB")
    image.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    print(
        f"  {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
        f"{path.stat().st_size // 1024} KB",
        flush=True,
    )


def test_readme_screenshots(browser, daphne_server, tmp_path):
    """The pages of the README's "A first look", with data, as a staff user sees them."""
    from django.core.files.uploadedfile import SimpleUploadedFile

    from eeg.simulate import cohort, simulate_session
    from recordings.services import recording_upload
    from tests.browser.staff_login import log_in_as_staff
    from tests.browser.test_study_staff_pages_in_chromium import paces_study

    # MEDIA_ROOT stays errp.testing's (a temporary folder): Daphne reads the same files.
    path = tmp_path / "S05_maze_raw.fif"
    simulate_session(cohort(5)[0], "maze", 40, seed=8).save(path, verbose="error")
    recording = recording_upload(
        upload=SimpleUploadedFile(path.name, path.read_bytes()), subject_code="S05", game="maze"
    )
    print(f"  uploaded recording {recording.pk}", flush=True)

    paces_study()

    jobs = None
    if os.environ.get(JOBS_ENV) == "1":
        from tests.browser.test_dashboards_in_chromium import _decoder_job, _variant

        print("  running a decoder job (in this process)", flush=True)
        job = _decoder_job(tmp_path)
        jobs = (job, _variant(job, n_splits=5, classifier="lr", band=[1.0, 10.0]))

    context = browser.new_context(
        viewport={"width": WIDTH, "height": int(os.environ.get(HEIGHT_ENV, "900"))}
    )
    page = context.new_page()
    try:
        log_in_as_staff(page, daphne_server, "/recordings/", "readme-screenshots")
        pages = [
            ("recordings", "/recordings/"),
            ("session", f"/recordings/{recording.pk}/#channel-form"),
            ("session-spectrum-scalp", f"/recordings/{recording.pk}/#psd-figure"),
            ("session-raw", f"/recordings/{recording.pk}/?t=20&filter=1-40#raw"),
            ("session-quality", f"/recordings/{recording.pk}/#quality-rules"),
            ("upload", "/recordings/upload/"),
            ("jobs", "/jobs/"),
            ("study-list", "/staff/studies/"),
            ("study-dashboard", "/staff/studies/pages/?pilot=1"),
            ("study-builder", "/staff/studies/pages/edit/"),
            ("study-builder-trial", "/staff/studies/pages/edit/#preview-trial"),
        ]
        if jobs:
            a, b = jobs
            pages[7:7] = [
                ("decoding", f"/dashboards/decoding/?job={a.pk}"),
                ("decoding-figures", f"/dashboards/decoding/?job={a.pk}#figures-maze"),
                (
                    "decoding-compare",
                    f"/dashboards/decoding/?job={a.pk}&compare={b.pk}#settings-diff",
                ),
            ]
        for name, url in pages:
            page.goto(f"{daphne_server}{url}")
            if name.startswith("study-builder"):
                page.wait_for_selector("#maze-grid button")
            anchor = url.partition("#")[2]
            if anchor:  # the part of the page the picture is about, at the window's top
                page.wait_for_selector(f"#{anchor}")
                page.evaluate(f"document.getElementById('{anchor}').scrollIntoView()")
            _save(page, name)
    finally:
        context.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="readme_screenshots.py",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out", type=Path, default=ROOT / "docs" / "screenshots",
        help="folder of the PNGs (default: docs/screenshots/)",
    )  # fmt: skip
    parser.add_argument(
        "--height", type=int, default=900, help="window height in px (default 900; width 1400)"
    )
    parser.add_argument(
        "--no-jobs", action="store_true",
        help="do not run the decoder job: no decoding dashboard pictures (faster)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    os.environ[OUT_ENV] = str(args.out.resolve())
    os.environ[HEIGHT_ENV] = str(args.height)
    os.environ[JOBS_ENV] = "0" if args.no_jobs else "1"
    os.chdir(ROOT)
    import pytest

    return pytest.main(
        [str(Path(__file__).resolve()), "-q", "-s", "-p", "no:cacheprovider",
         "-o", "timeout=1800", "-n", "0"]
    )  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
