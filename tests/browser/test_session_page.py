"""The session page in Chromium, as a researcher sees it at a desktop (1400 px) and a phone
(390 px) width: nothing wider than the window, no text under 11 px, the numbers it shows
equal to those computed from the stored recording, and its choices (channel, topography
window, go-to-time, filter, scale) and a bad query (a styled 400 with the reason)."""

import os
from pathlib import Path

import pytest

from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]

SMALL_TEXT = """() => {
  const small = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  while (walker.nextNode()) {
    const node = walker.currentNode, el = node.parentElement;
    if (!el || !node.textContent.trim() || el.closest('title, option, script')) continue;
    const style = getComputedStyle(el);
    if (style.display === 'none' || style.visibility === 'hidden') continue;
    let size = parseFloat(style.fontSize);
    if (el instanceof SVGElement) {  // drawn at the figure's scale
      const m = el.getScreenCTM();
      size *= Math.hypot(m.a, m.b);
    }
    if (size < 10.95) small.push(`${el.tagName} "${node.textContent.trim().slice(0, 30)}" ${size.toFixed(1)}px`);
  }
  return small;
}"""
OVERFLOW = "() => document.documentElement.scrollWidth - document.documentElement.clientWidth"
WIDE = """() => {
  const width = document.documentElement.clientWidth;
  return [...document.querySelectorAll('body *')]
    .filter(el => el.getBoundingClientRect().right > width + 0.5 && !el.closest('.figure, .table-scroll'))
    .slice(0, 8).map(el => `${el.tagName}#${el.id}.${el.className} ${el.getBoundingClientRect().right}`);
}"""


def _screenshot(page, tmp_path, name):
    folder = Path(os.environ.get("ERRP_SCREENSHOTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(folder / f"session-{name}.png"), full_page=True)


def _check_layout(page, tmp_path, name):
    assert page.evaluate(OVERFLOW) <= 0, (name, page.evaluate(WIDE))
    assert page.evaluate(SMALL_TEXT) == [], name
    _screenshot(page, tmp_path, name)


def test_the_session_page_at_desktop_and_phone_widths(browser, daphne_server, tmp_path):
    from eeg.simulate import cohort, simulate_session
    from recordings import analysis
    from recordings.models import Recording
    from recordings.session_svg import nice_scale

    path = tmp_path / "S05_maze_raw.fif"
    simulate_session(cohort(5)[0], "maze", 40, seed=8).save(path, verbose="error")
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    try:
        log_in_as_staff(page, daphne_server, "/recordings/upload/", "session-viewer")
        page.fill("input[name=subject]", "S05")
        page.set_input_files("#file-input", [str(path)])
        page.wait_for_selector("#upload-list li.accepted")
        page.locator("#upload-list li.accepted a").first.click()
        page.wait_for_selector("#raw-figure svg")
        recording = Recording.objects.get(subject__code="S05")
        report = recording.report
        url = f"{daphne_server}/recordings/{recording.pk}/"

        # The numbers shown are those of the stored recording.
        counts = report["views"]["erp"]["counts"]
        assert counts["commission"] and counts["omission"] and counts["correct"]
        for name in ("commission", "omission", "correct"):
            assert page.locator(f"#n-{name}").inner_text() == str(counts[name])
        assert "Fz, Cz" in page.locator("#erp-channels").inner_text()
        lane = nice_scale(8 * report["quality_summary"]["median_sd_uv"])
        assert page.locator("#lane-uv").inner_text() == str(lane)
        assert page.locator("#raw-figure svg").get_attribute("data-lane-uv") == str(lane)
        topo = analysis.topography_at(report["views"]["topography"], 200, 400)
        limit = max(abs(p["uv"]) for p in topo["points"])
        ticks = page.locator("#scalp-figure .colour-bar-tick").all_text_contents()
        assert ticks == [f"{limit:+.2f}", "+0.00", f"{-limit:+.2f}"]
        shown = {
            row.get_attribute("data-channel"): row.get_attribute("data-verdict")
            for row in page.locator("#quality tbody tr").all()
        }
        assert shown == {r["channel"]: r["verdict"] for r in report["channel_quality"]}
        assert page.locator("#file-format").inner_text() == "FIF"
        _check_layout(page, tmp_path, "1400")

        # One channel choice for the averages and the spectrum.
        page.select_option("#channel-form select[name=channel]", "Pz")
        page.locator("#channel-form button").click()
        page.wait_for_url("**channel=Pz**")
        assert page.locator("#psd-figure figcaption").inner_text() == "Power spectrum at Pz"
        assert "µV (Pz)" in page.locator("#erp-figure").inner_html()

        # The topography's window.
        page.fill("#channel-form input[name=from]", "300")
        page.fill("#channel-form input[name=to]", "500")
        page.select_option("#channel-form select[name=topo]", "omission")
        page.locator("#channel-form button").click()
        page.wait_for_url("**from=300**")
        caption = page.locator("#scalp-figure figcaption").inner_text()
        assert caption == "ErrP topography, 300 to 500 ms"
        omission = analysis.topography_at(
            report["views"]["topography"], 300, 500, errors="omission"
        )
        title = page.locator("#scalp-figure svg > text").last.text_content()
        assert (
            title
            == f"omission − correct, 300 to 500 ms (n={counts['omission']} / {counts['correct']})"
        )
        dots = page.locator("#scalp-figure circle.electrode")
        assert {
            d.get_attribute("data-name"): float(d.get_attribute("data-uv")) for d in dots.all()
        } == {p["name"]: round(p["uv"], 3) for p in omission["points"]}

        # Go to a time, a filter: the lane's scale stays the recording's.
        page.fill("#raw-form input[name=t]", "20")
        page.select_option("#raw-form select[name=filter]", "1-40")
        page.locator("#raw-form button").click()
        page.wait_for_url("**t=20**")
        assert "Raw signal, 20.0–30.0 s" in page.locator("#raw").inner_text()
        assert "band-pass 1–40 Hz" in page.locator("#raw-settings").inner_text()
        assert page.locator("#raw-figure svg").get_attribute("data-lane-uv") == str(lane)
        assert "Pz" in page.url and "from=300" in page.url and "topo=omission" in page.url
        page.locator("#raw-next").click()
        page.wait_for_url("**t=30**")
        assert page.locator("#raw-figure svg").get_attribute("data-lane-uv") == str(lane)

        # The phone: the same page, nothing wider than the window, nothing under 11 px.
        page.set_viewport_size({"width": 390, "height": 844})
        page.goto(url)
        _check_layout(page, tmp_path, "390")
        width = page.evaluate("document.documentElement.clientWidth")
        box = page.locator("#raw-figure").bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= width + 0.5  # scrolls within

        # A bad query: the site's own page with the reason, and a 400.
        for query, reason in (
            ("t=abc", "t must be a plain number"),
            ("from=500&to=300", "from must be before to"),
            ("channel=%3Cscript%3Ealert(1)%3C/script%3E", "no channel"),
        ):
            response = page.goto(f"{url}?{query}")
            assert response.status == 400, query
            assert reason in page.locator("#bad-request-reason").inner_text()
            assert page.locator("header.topbar").count() == 1
            assert page.evaluate(OVERFLOW) <= 0
        _screenshot(page, tmp_path, "400")
        page.locator("#bad-request-back").click()
        page.wait_for_selector("#raw-figure svg")
    finally:
        context.close()
