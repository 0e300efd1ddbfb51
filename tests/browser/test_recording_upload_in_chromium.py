"""Staff drop session files on the upload page and see each file's verdict."""

import pytest

from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def test_dropped_files_show_progress_and_the_validation_result(page, daphne_server, tmp_path):
    from eeg.simulate import cohort, simulate_session

    good = tmp_path / "S03_wobble_raw.fif"
    simulate_session(cohort(5)[2], "wobble", 16, seed=5, pause=2.0).save(good, verbose="error")
    bad = tmp_path / "notes.edf"
    bad.write_bytes(b"not an EDF header at all" * 20)

    log_in_as_staff(page, daphne_server, "/recordings/upload/", "uploader")
    page.fill("input[name=subject]", "S03")
    page.select_option("select[name=game]", "wobble")
    page.set_input_files("#file-input", [str(good), str(bad)])
    page.wait_for_selector("#upload-list li.accepted")
    page.wait_for_selector("#upload-list li.rejected")
    accepted = page.locator("li.accepted .verdict").inner_text()
    rejected = page.locator("li.rejected .verdict").inner_text()
    assert "accepted: 16 markers, 16 channels" in accepted
    assert rejected.startswith("rejected (400)")
    assert page.locator("li.accepted progress").get_attribute("value") is not None
    # The subject field's pattern is a valid expression for the browser's own check (the v
    # flag, which refuses an unescaped '-' at the end of a class), and it runs.
    pattern = page.locator("input[name=subject]").get_attribute("pattern")
    assert page.evaluate("(p) => { new RegExp(p, 'v'); return true; }", pattern)
    assert page.evaluate("document.querySelector('input[name=subject]').checkValidity()")
    # The same file again: a 409 that links the recording it duplicates.
    page.set_input_files("#file-input", [str(good)])
    page.wait_for_selector("#upload-list li.rejected[data-status='409']")
    duplicate = page.locator("li.rejected[data-status='409'] .verdict")
    assert "this file was uploaded before" in duplicate.inner_text()
    assert duplicate.locator("a").get_attribute("href").startswith("/recordings/")
    page.locator("li.accepted a").first.click()
    assert "S03 · Wobble" in page.locator("h1").inner_text()
    nav = page.locator("header nav").inner_text()
    assert "Sessions" in nav and "Studies" in nav


def test_a_drop_groups_side_cars_and_brainvision_triplets_into_recordings(
    page, daphne_server, tmp_path
):
    """Every file ErrP Lab writes, the page accepts: a BrainVision triplet dropped as three
    files, an OpenViBE CSV with its markers side-car; the game from each file's markers and
    the subject from each file's name; a part without its partners is refused before sending."""
    from eeg.io import write_recording
    from eeg.simulate import cohort, simulate_session
    from recordings.models import Recording

    subjects = cohort(5)
    write_recording(
        tmp_path / "sub-07_catch.vhdr", simulate_session(subjects[0], "catch", 12, seed=2)
    )
    write_recording(
        tmp_path / "S04_maze.csv", simulate_session(subjects[1], "maze", 12, seed=3), "openvibe"
    )
    (tmp_path / "lonely.vmrk").write_text("Brain Vision Data Exchange Marker File, Version 1.0\n")
    files = sorted(str(p) for p in tmp_path.iterdir())
    assert len(files) == 6  # .vhdr .vmrk .eeg, .csv .markers.json, the lonely .vmrk

    log_in_as_staff(page, daphne_server, "/recordings/upload/", "uploader")
    assert page.locator("select[name=game]").input_value() == "auto"
    page.set_input_files("#file-input", files)
    page.wait_for_function(
        "() => document.querySelectorAll('#upload-list li.accepted').length == 2"
    )
    rows = page.locator("#upload-list li")
    assert rows.count() == 3  # two recordings and the refused part
    lonely = page.locator("#upload-list li.rejected[data-status='local'] .verdict").inner_text()
    assert "missing .vhdr, .eeg" in lonely
    stored = {r.original_name: (r.subject.code, r.game) for r in Recording.objects.all()}
    assert stored == {"sub-07_catch.zip": ("07", "catch"), "S04_maze.csv": ("S04", "maze")}
    assert Recording.objects.get(game="maze").n_markers == 12
