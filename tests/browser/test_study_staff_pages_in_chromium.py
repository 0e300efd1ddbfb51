"""The study's staff pages in real Chromium at 1400 px and 390 px (issue 25): no horizontal
overflow, no text under 11 px (HTML and the charts' SVG, as drawn), pilot sessions marked
behind the switch, the builder's preview beside the form with one playable trial, the
structured editors writing the JSON, and the dashboard's numbers checked against the export
the same browser downloads."""

from __future__ import annotations

import csv
import io
from datetime import timedelta

import pytest

from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]

WIDTHS = (1400, 390)

MEASURE_JS = """
() => {
  const doc = document.documentElement;
  const small = [];
  for (const el of document.querySelectorAll("body *")) {
    if (["SCRIPT", "STYLE", "svg", "SVG"].includes(el.tagName) || el.closest("svg")) continue;
    const own = [...el.childNodes].some((n) => n.nodeType === 3 && n.textContent.trim());
    if (!own || !el.getClientRects().length) continue;
    const size = parseFloat(getComputedStyle(el).fontSize);
    if (size < 11) small.push(`${el.tagName}.${el.className} ${size}px: ${el.textContent.trim().slice(0, 40)}`);
  }
  for (const svg of document.querySelectorAll("svg")) {
    const box = svg.getBoundingClientRect();
    const view = svg.viewBox && svg.viewBox.baseVal;
    if (!box.width || !view || !view.width) continue;
    const scale = box.width / view.width;
    for (const text of svg.querySelectorAll("text")) {
      const size = parseFloat(getComputedStyle(text).fontSize) * scale;
      if (size < 11 - 1e-6) small.push(`svg text ${size.toFixed(1)}px: ${text.textContent.slice(0, 40)}`);
    }
    for (const text of svg.querySelectorAll("text")) {  // a legend or label cut off by the edge
      const r = text.getBoundingClientRect();
      if (r.width && (r.right > box.right + 1 || r.left < box.left - 1)) {
        small.push(`svg text outside its chart: ${text.textContent.slice(0, 40)}`);
      }
    }
  }
  const wide = [];  // what sticks out, for the failure message
  for (const el of document.querySelectorAll("body *")) {
    const r = el.getBoundingClientRect();
    if (r.right > window.innerWidth + 1 && !el.closest(".table-scroll, .charts figure, svg")) {
      wide.push(`${el.tagName}#${el.id}.${el.className} right=${Math.round(r.right)}`);
    }
  }
  return { scrollWidth: doc.scrollWidth, width: window.innerWidth, small, wide: wide.slice(0, 8) };
}
"""


def _records(session, *, label):
    """Every main move answered (``label="truth"``: right; ``"mixed"``: every other one
    wrong), a survey per part and a frame report per trial, as the browser sends them."""
    records, seq, onset = [], 1, 1000.0
    for i, instance in enumerate(session.plan["instances"]):
        for t, moves in enumerate(instance["trials"]):
            for m, move in enumerate(moves):
                truth = "correct" if move["outcome"] == "correct" else "wrong"
                flip = {"correct": "wrong", "wrong": "correct"}[truth]
                response = truth if label == "truth" or m % 2 == 0 else flip
                records.append({
                    "type": "move", "seq": seq, "phase": "main", "instance": i, "trial": t,
                    "move": m, "onset": onset, "scheduled": onset - 1.0, "origin": 1.7e12,
                    "response": response, "response_ts": onset + 300.04, "extra_presses": 0,
                    "interrupted": False,
                })  # fmt: skip
                seq += 1
                onset += 1000.0
            records.append({
                "type": "frames", "seq": seq, "scope": "instance", "instance": i, "trial": t,
                "frames": 600, "mean": 16.67, "sd": 0.4, "median": 16.67, "p95": 17.1,
                "max": 20.0, "dropped": 1, "late_onsets": 0, "hidden": 0,
            })  # fmt: skip
            seq += 1
        records.append({
            "type": "survey", "seq": seq, "instance": i,
            "answers": {"comfort": 5, "able_all": True, "remarks": f"<b>part {i}</b> was fine"},
        })  # fmt: skip
        seq += 1
    return records


def _take(study, *, pilot=False, label="truth"):
    from studies import services
    from studies.models import StudySession
    from studies.plausibility import earliest_offsets_s
    from studies.selectors import plan_index
    from studies.validation import parse_batch

    session, _ = services.session_start(study=study, source="anonymous", pilot=pilot)
    span = max(earliest_offsets_s(plan_index(session)).values(), default=0.0)
    StudySession.objects.filter(pk=session.pk).update(
        started_at=session.started_at - timedelta(seconds=span + 1.0)
    )
    session.refresh_from_db()
    _, parsed = parse_batch({"batch": 1, "records": _records(session, label=label)})
    services.records_ingest(session=session, batch=1, records=parsed)
    services.session_complete(session=session)
    return session


def paces_study():
    """A study at paces 0.75 and 1.25 s with a free-text survey item, one session taken
    (every other answer wrong) and one pilot session: what these tests and the README's
    screenshots (``scripts/readme_screenshots.py``) show."""
    from studies import defaults
    from studies.models import Study

    study = Study.objects.create(
        slug="pages", title="Paces 0.75 and 1.25", intervals_s=[0.75, 1.25],
        trials_per_instance=1, max_moves_per_trial=5, practice_moves=0, lead_in_s=0.3,
        survey_items=[
            *defaults.default_survey_items()[:2],
            {"key": "remarks", "type": "text", "text": "Anything else?"},
        ],
    )  # fmt: skip
    _take(study, label="mixed")
    _take(study, pilot=True)
    return study


@pytest.fixture
def study(db):
    return paces_study()


def _check_layout(page, where):
    measured = page.evaluate(MEASURE_JS)
    assert measured["scrollWidth"] <= measured["width"], (where, measured)
    assert not measured["small"], (where, measured["small"][:8])


def test_staff_pages_fit_and_read_at_1400_and_390_px(page, daphne_server, study, tmp_path):
    log_in_as_staff(page, daphne_server, "/staff/studies/", "pages")
    paths = [
        "/staff/studies/",
        "/staff/studies/pages/",
        "/staff/studies/pages/?pilot=1",
        "/staff/studies/pages/participants/",
        "/staff/studies/pages/comparison/",
        "/staff/studies/pages/edit/",
        "/staff/studies/new/",
    ]
    problems = []
    for width in WIDTHS:
        page.set_viewport_size({"width": width, "height": 900})
        for path in paths:
            page.goto(f"{daphne_server}{path}")
            page.wait_for_load_state("load")
            try:
                _check_layout(page, f"{path} at {width} px")
            except AssertionError as error:
                problems.append(str(error))
            name = path.strip("/").replace("/", "_").replace("?", "_") or "index"
            page.screenshot(path=str(tmp_path / f"{name}-{width}.png"), full_page=True)
    assert not problems, problems


def test_pilot_sessions_are_marked_behind_the_switch(page, daphne_server, study):
    log_in_as_staff(page, daphne_server, "/staff/studies/pages/", "pilot-switch")
    live = page.locator("#live")
    assert live.locator("[data-count=completed]").inner_text() == "1"
    assert "left out" in page.locator("#pilot-note").inner_text()
    assert page.locator("#sessions-table .pilot-badge").count() == 0
    page.check("input[name=pilot]")
    page.get_by_role("button", name="Apply").click()
    page.wait_for_url("**/staff/studies/pages/?pilot=1")
    assert live.locator("[data-count=completed]").inner_text() == "2"
    assert page.locator("#sessions-table tr.pilot .pilot-badge").count() == 1
    assert page.locator("#pilot-note").is_visible()
    assert page.locator("#export-csv").get_attribute("href").endswith("?pilot=1")
    # the live panel keeps counting the pilot session when it refreshes
    page.wait_for_function("() => document.getElementById('live').dataset.updated")
    assert live.locator("[data-count=completed]").inner_text() == "2"


def test_the_dashboard_numbers_are_the_exports(page, daphne_server, study):
    log_in_as_staff(page, daphne_server, "/staff/studies/pages/", "numbers")
    download = page.request.get(f"{daphne_server}/staff/studies/pages/export.csv?record=move")
    assert download.ok
    rows = list(csv.DictReader(io.StringIO(download.text())))
    for interval in ("0.75", "1.25"):
        moves = [r for r in rows if r["instance_interval_s"] == interval]
        assert moves, interval
        correct = [r for r in moves if r["move_correct"] == "true"]
        wrong = [r for r in moves if r["move_correct"] == "false"]
        cells = page.locator(f"#table-all tr:has(td[data-interval='{interval}']) td")
        texts = cells.all_inner_texts()
        assert texts[0] == interval  # the pace as configured, not "0.8" / "1.3"
        assert (
            texts[2]
            == f"{100 * sum(r['response'] == 'correct' for r in correct) / len(correct):.1f}"
        )
        if wrong:
            assert (
                texts[3] == f"{100 * sum(r['response'] == 'wrong' for r in wrong) / len(wrong):.1f}"
            )
        assert texts[-1] == str(len(moves))
        header = page.locator(f"#survey-table th[data-interval='{interval}']").inner_text()
        assert header.startswith(f"{interval} s")
    answers = page.locator("#survey-table .text-answers li").all_inner_texts()
    assert "<b>part 0</b> was fine" in answers  # shown as text, not as markup


def test_the_builder_preview_beside_the_form_with_a_playable_trial(page, daphne_server, study):
    errors = []  # script errors and CSP refusals (the staff pages' CSP allows no inline code)
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    missing = []
    page.on("response", lambda r: missing.append(r.url) if r.status == 404 else None)
    log_in_as_staff(page, daphne_server, "/staff/studies/pages/edit/", "builder-pages")
    page.set_viewport_size({"width": 1400, "height": 900})
    page.reload()
    page.wait_for_selector("#maze-grid button")  # the structured editors are up
    drawn = page.evaluate(
        """() => { const c = document.getElementById('preview-canvas');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        const colours = new Set(); for (let i = 0; i < d.length; i += 4 * 7) colours.add(d[i] << 16 | d[i + 1] << 8 | d[i + 2]);
        return { width: c.width, colours: colours.size }; }"""
    )
    assert drawn["width"] > 50 and drawn["colours"] >= 3  # walls, free cells, agent/target
    form = page.locator("#study-builder").bounding_box()
    preview = page.locator("#builder-preview").bounding_box()
    assert preview["x"] >= form["x"] + form["width"] - 1  # beside, not below
    assert preview["y"] < form["y"] + 200
    # one trial plays: keys are taken, and the result says how many were right
    page.get_by_role("button", name="Play the trial").click()
    page.wait_for_function(
        "() => /Move 1 of/.test(document.getElementById('preview-status').textContent)"
    )
    for _ in range(3):
        page.keyboard.press("j")
        page.wait_for_timeout(760)
    page.wait_for_function(
        "() => document.getElementById('preview-status').dataset.done === '1'", timeout=15000
    )
    assert "moves labelled" in page.locator("#preview-status").inner_text()
    # the structured maze editor writes the JSON
    before = page.locator("textarea[name=maze]").input_value()
    page.locator("#maze-grid button.wall").first.click()
    after = page.locator("textarea[name=maze]").input_value()
    assert after != before
    # the survey editor adds a question to the JSON; the preview follows
    page.get_by_role("button", name="Add a question").click()
    last = page.locator("#survey-editor .item").last
    last.locator("textarea[data-part=text]").fill("How tired are you now?")
    page.wait_for_function(
        "() => document.getElementById('builder-preview').innerText.includes('How tired are you now?')"
    )
    assert "How tired are you now?" in page.locator("textarea[name=survey_items]").input_value()
    # a broken JSON edit says where
    page.locator("details.advanced summary").first.click()
    page.locator("textarea[name=maze]").fill('{"layout": ["111",\n "101" "111"]}')
    page.get_by_role("button", name="Save").click()
    error = page.locator(".field-error[data-field=maze]").inner_text()
    assert "line 2, column 8" in error
    # at 390 px the preview comes below the form, and nothing overflows
    page.set_viewport_size({"width": 390, "height": 900})
    form = page.locator("#study-builder").bounding_box()
    preview = page.locator("#builder-preview").bounding_box()
    assert preview["y"] >= form["y"] + form["height"] - 1
    _check_layout(page, "builder with an error at 390 px")
    missing = [url for url in missing if not url.endswith("/favicon.ico")]
    assert not missing, missing
    assert not [e for e in errors if "400" not in e and "404" not in e], errors
