"""The session page's work on a long recording: time and peak memory of a first view and of
paging the raw signal, beside the page as it was (the file loaded whole, every figure
computed again on each view), in the same run.

The recording is a simulated observation session (``eeg.simulate``, 16 channels at 125 Hz by
default, ``--actions`` actions 1.5 s apart) written as the normalised FIF the platform
stores. Each variant runs the view's computations (``recordings.views``' helpers without the
HTTP request: the staff page only adds a template): the first view, then ``--pages`` views
of further 10 s pages. Time is wall time without tracing; peak memory is ``tracemalloc``'s
(NumPy's buffers included), from a second, traced call of the same view.

    .venv/bin/python benchmarks/bench_session_page.py [--actions 2400] [--pages 5]

Writes ``benchmarks/results/session_page.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
import tracemalloc
from pathlib import Path

from errp.paths import put_on_path

REPO = Path(__file__).resolve().parents[1]
put_on_path()  # the Django apps (platform/) importable
RESULTS = REPO / "benchmarks" / "results" / "session_page.json"
logger = logging.getLogger("bench_session_page")


class _Stored:
    """What the view reads of a ``Recording`` row."""

    def __init__(self, path: Path) -> None:
        self.pk, self.sha256, self.report = 1, "0" * 64, {}
        self.normalised = type("F", (), {"name": str(path)})()


def reference_views(path: Path, start_s: float) -> dict:
    """The page before: the file loaded whole and every figure computed on each view."""
    import mne

    from recordings import analysis

    raw = mne.io.read_raw_fif(path, preload=True, verbose="error")
    return {
        "erp": analysis.erp_with_bands(raw, None),
        "spectrum": analysis.power_spectrum(raw, None),
        "window": analysis.raw_window(raw, start_s),
        "topography": analysis.topography_data(raw),
    }


def current_views(path: Path, start_s: float) -> dict:
    """The page now (``recordings.views._session_views``' reading, without the template)."""
    import mne

    from recordings import analysis, views

    raw = mne.io.read_raw_fif(path, preload=False, verbose="error")
    summary = views._summary_views(_Stored(path), raw, None)
    window = analysis.raw_window(raw, start_s)
    raw.close()
    return {**summary, "window": window}


def measure(function, path: Path, pages: int) -> dict:
    def one(start_s, *, first=False):
        # Timed without tracemalloc (which slows Python), then its peak measured on a second
        # call of the same view; the first view's second call is the cached one, so the
        # first view's memory is measured by a call that computes (a cleared cache).
        started = time.perf_counter()
        out = function(path, start_s)
        seconds = time.perf_counter() - started
        if first:
            cache.clear()
        tracemalloc.start()
        function(path, start_s)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return out, seconds, peak

    from django.core.cache import cache

    cache.clear()
    first, seconds, peak = one(0.0, first=True)
    paging = [one(10.0 * (k + 1))[1:] for k in range(pages)]
    return {
        "first_view_s": round(seconds, 3),
        "first_view_peak_mb": round(peak / 1e6, 1),
        "page_s_mean": round(sum(s for s, _ in paging) / len(paging), 3),
        "page_peak_mb_max": round(max(p for _, p in paging) / 1e6, 1),
        "n_error": (first["erp"] or {}).get("n_error"),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--actions", type=int, default=2400, help="actions in the session")
    parser.add_argument("--pages", type=int, default=5, help="raw pages viewed after the first")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")
    os.environ.setdefault("ERRP_VAR_DIR", tempfile.mkdtemp(prefix="errp-bench-page-"))
    import django

    django.setup()
    from eeg.simulate import cohort, simulate_session

    raw = simulate_session(cohort(5)[0], "maze", args.actions, seed=11)
    folder = Path(tempfile.mkdtemp(prefix="errp-bench-page-"))
    path = folder / "session_raw.fif"
    raw.save(path, verbose="error")
    minutes = raw.times[-1] / 60
    logger.info(
        "%d channels, %.0f Hz, %.1f min, %.1f MB on disk",
        len(raw.ch_names), raw.info["sfreq"], minutes, path.stat().st_size / 1e6,
    )  # fmt: skip
    del raw
    reference_views(path, 0.0)  # imports and first-call set-up, for neither variant to pay
    results = {
        "reference (loaded whole, computed each view)": measure(reference_views, path, args.pages),
        "this checkout": measure(current_views, path, args.pages),
    }
    for label, row in results.items():
        logger.info(
            "%-46s first view %6.2f s, %7.1f MB peak; a page %6.3f s, %7.1f MB peak",
            label, row["first_view_s"], row["first_view_peak_mb"], row["page_s_mean"],
            row["page_peak_mb_max"],
        )  # fmt: skip
    out = {
        "benchmark": "session_page",
        "recording": {
            "actions": args.actions,
            "minutes": round(minutes, 1),
            "bytes": path.stat().st_size,
        },  # fmt: skip
        "pages": args.pages,
        "results": results,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=2) + "\n")
    logger.info("wrote %s", args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
