"""Staff pages of sessions: the list, the session page with its figures, BIDS export."""

import io
import json
import zipfile

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from recordings.models import Recording
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db


@pytest.fixture
def stored(client, maze_fif):
    token = rig_create_token(name="bench")[1]
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    response = client.post(
        "/api/recordings/",
        {"file": upload, "subject": "S01", "game": "maze"},
        HTTP_AUTHORIZATION=f"Token {token}",
    )
    assert response.status_code == 201
    return Recording.objects.get(pk=response.json()["id"])


@pytest.mark.parametrize(
    "url", ["/recordings/", "/recordings/upload/", "/recordings/{id}/", "/recordings/{id}/original"]
)
def test_session_pages_need_staff(client, django_user_model, stored, url):
    url = url.format(id=stored.pk)
    assert client.get(url).status_code == 302
    django_user_model.objects.create_user("someone", password="a-long-passphrase")
    client.login(username="someone", password="a-long-passphrase")
    assert client.get(url).status_code == 302


def test_the_session_page_shows_metadata_timeline_erp_and_channel_quality(admin_client, stored):
    html = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    assert stored.sha256 in html and "S01" in html and "24 SAPs" in html
    # timeline, averages, their differences, power spectrum, ErrP topomap, raw signal
    assert html.count("<svg") == 6
    assert "commission − correct" in html and "95 % confidence" in html
    for row in stored.report["channel_quality"]:
        assert f"<td>{row['channel']}</td>" in html
    assert 'id="scalp-figure"' in html and "Cz: " in html  # a channel's value on hover
    assert "dB re 1 µV²/Hz" in html and 'id="raw-next"' in html and 'id="raw-previous"' not in html
    assert '<span id="file-format">FIF</span>' in html


def test_the_averages_and_the_spectrum_share_one_symmetric_fronto_central_choice(
    admin_client, stored
):
    """The simulated cap has Fz and Cz of Fz, FCz, Cz, FC1, FC2 (no C3 without C4): the page
    says which were used and which are missing, and the spectrum is at the same mean."""
    html = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    assert "mean of Fz, Cz (FCz, FC1, FC2 not in this recording)" in html
    assert "µV (Fz, Cz)" in html and "C3" not in html.split('id="erp-figure"')[1].split("</div>")[0]
    assert "Power spectrum at the fronto-central mean" in html
    assert "■ fronto-central mean" in html  # the spectrum's line is the same choice
    pz = admin_client.get(f"/recordings/{stored.pk}/?channel=Pz").content.decode()
    assert "µV (Pz)" in pz and "Power spectrum at Pz" in pz and "■ Pz" in pz


def test_errors_are_split_into_commission_and_omission_with_n_per_class(admin_client, stored):
    html = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    erp = stored.report["views"]["erp"]
    counts = erp["counts"]
    assert sum(counts.values()) + len(erp["dropped"]) == 24
    assert f'<span id="n-commission">{counts["commission"]}</span>' in html
    assert f'<span id="n-omission">{counts["omission"]}</span>' in html
    assert f'<span id="n-correct">{counts["correct"]}</span>' in html
    for name in erp["classes"]:
        assert f"{name} (n={counts[name]})" in html
    assert "error (n=" not in html  # never pooled
    outcomes = [event["outcome"] for event in stored.report["timeline"]]
    for name in ("commission", "omission", "correct"):
        dropped = sum(d["outcome"] == name for d in erp["dropped"])
        assert counts[name] == outcomes.count(name) - dropped


def test_the_topography_window_is_chosen_and_shown_with_a_colour_bar(admin_client, stored):
    from recordings import analysis

    html = admin_client.get(f"/recordings/{stored.pk}/?from=300&to=500").content.decode()
    assert "ErrP topography, 300 to 500 ms" in html and 'class="colour-bar-tick"' in html
    expected = analysis.topography_at(stored.report["views"]["topography"], 300, 500)
    limit = max(abs(p["uv"]) for p in expected["points"])
    assert f"{limit:+.2f}" in html and f"{-limit:+.2f}" in html  # the bar's ends
    for point in expected["points"]:
        assert f'data-name="{point["name"]}" data-uv="{point["uv"]:.3f}"' in html
    default = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    assert "ErrP topography, 200 to 400 ms" in default
    counts = stored.report["views"]["erp"]["counts"]
    for errors in ("commission", "omission"):
        response = admin_client.get(f"/recordings/{stored.pk}/?topo={errors}&t=10&filter=1-40")
        if not counts[errors]:
            assert response.status_code == 400 and f"no {errors} error" in response.content.decode()
            continue
        page = response.content.decode()
        one = analysis.topography_at(stored.report["views"]["topography"], 200, 400, errors=errors)
        assert f"{errors} − correct, 200 to 400 ms (n={counts[errors]} / " in page
        for point in one["points"]:
            assert f'data-name="{point["name"]}" data-uv="{point["uv"]:.3f}"' in page
        # paging the raw view keeps every other choice
        later = page.split('id="raw-next"')[0].rsplit('href="', 1)[1].split('"')[0]
        assert later.startswith("?t=20&amp;") and later.endswith("#raw")
        for kept in (f"topo={errors}", "from=200", "to=400", "filter=1-40"):
            assert kept in later.removesuffix("#raw").split("&amp;"), (kept, later)


def test_the_raw_view_keeps_one_scale_across_pages_and_offers_filters(admin_client, stored):
    import re

    pages = [
        admin_client.get(f"/recordings/{stored.pk}/?t={t}").content.decode() for t in (0, 10, 20)
    ]
    lanes = {re.search(r'data-lane-uv="([0-9.]+)"', page).group(1) for page in pages}
    assert len(lanes) == 1  # one scale, whatever the page holds
    from recordings.session_svg import nice_scale

    median_sd = sorted(r["std_uv"] for r in stored.report["channel_quality"])
    assert float(lanes.pop()) == nice_scale(8 * stored.report["quality_summary"]["median_sd_uv"])
    assert median_sd
    chosen = admin_client.get(f"/recordings/{stored.pk}/?t=10&scale=5&filter=1-40").content
    chosen = chosen.decode()
    assert 'data-lane-uv="5"' in chosen and "band-pass 1–40 Hz" in chosen
    assert "✂" in chosen  # 5 µV lanes clip the traces, which say so
    assert 'name="t"' in chosen and 'id="raw-form"' in chosen  # go to a time
    assert "µV</text>" in chosen and ">1 s</text>" in chosen  # the scale bar
    off = admin_client.get(f"/recordings/{stored.pk}/?filter=off").content.decode()
    assert "none (median removed)" in off


@pytest.mark.parametrize(
    "query, problem",
    [
        ("channel=Nope", "no channel"),
        ("channel=%3Cscript%3E", "no channel"),
        ("channel=Cz%00", "no channel"),
        ("channel=" + "Cz" * 3000, "no channel"),
        ("channel=Cz&channel=Nope", "no channel"),  # the last one counts
        ("t=abc", "t must be a plain number"),
        ("t=-5", "t must be between"),
        ("t=99999", "t must be between"),
        ("t=nan", "t must be a plain number"),
        ("t=1e3", "t must be a plain number"),
        ("t=%EF%BC%95", "t must be a plain number"),  # a full-width digit
        ("t=" + "1" * 40, "t must be a plain number"),
        ("from=abc", "from must be a plain number"),
        ("from=-900", "from must be between"),
        ("to=inf", "to must be a plain number"),
        ("from=500&to=300", "from must be before to"),
        ("from=300&to=300", "from must be before to"),
        ("from=301&to=302", "no time point"),
        ("topo=bogus", "topo must be one of"),
        ("topo=%3Cscript%3E", "topo must be one of"),
        ("topo=Errors", "topo must be one of"),
        ("topo=errors%00", "topo must be one of"),
        ("filter=2-3", "filter must be one of"),
        ("filter=%3Cb%3E", "filter must be one of"),
        ("filter=HP1", "filter must be one of"),
        ("scale=7", "scale must be auto or one of"),
        ("scale=-10", "scale must be auto or one of"),
        ("scale=1e9", "scale must be auto or one of"),
    ],
)
def test_a_query_that_cannot_be_used_is_a_styled_400_with_the_reason(
    admin_client, stored, query, problem
):
    response = admin_client.get(f"/recordings/{stored.pk}/?{query}")
    page = response.content.decode()
    assert response.status_code == 400 and problem in page, (query, page[-600:])
    assert response["Content-Type"].startswith("text/html")
    assert '<header class="topbar">' in page and 'id="bad-request-reason"' in page
    assert f'href="/recordings/{stored.pk}/"' in page  # back to the page's defaults
    assert "<script>" not in page and "<b>" not in page


def test_a_channel_that_is_not_eeg_is_refused_and_not_offered(admin_client, stored):
    report = dict(stored.report)
    spectrum = dict(report["views"]["spectrum"])
    spectrum["by_channel"] = {k: v for k, v in spectrum["by_channel"].items() if k != "Pz"}
    report["views"] = {**report["views"], "spectrum": spectrum}
    Recording.objects.filter(pk=stored.pk).update(report=report)
    response = admin_client.get(f"/recordings/{stored.pk}/?channel=Pz")
    assert (
        response.status_code == 400 and "no EEG channel &#x27;Pz&#x27;" in response.content.decode()
    )
    page = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    assert '<option value="Pz"' not in page and '<option value="Cz"' in page


def test_a_channel_and_a_page_of_raw_signal_are_chosen_from_the_page(admin_client, stored):
    page = admin_client.get(f"/recordings/{stored.pk}/?channel=Pz&t=10").content.decode()
    assert "µV (Pz)" in page and '<option value="Pz" selected>' in page
    assert "Raw signal, 10.0–20.0 s" in page and 'id="raw-previous"' in page


def test_the_page_loads_the_figures_computed_at_upload_and_reads_only_its_page(
    admin_client, stored, monkeypatch
):
    """The averages, spectrum and topography of the whole recording were computed where the
    upload was read: the web process computes none of them, opens the file without loading
    it, and computes a chosen channel's average once."""
    import mne
    from django.core.cache import cache

    from recordings import analysis

    cache.clear()  # an earlier test may have viewed the same file under the same id
    calls = {"topography": 0, "erp": 0, "spectrum": 0}
    opened = []
    real_topography, real_erp, real_read = (
        analysis.topography_data, analysis.erp_with_bands, mne.io.read_raw_fif
    )  # fmt: skip

    def topography(raw):
        calls["topography"] += 1
        return real_topography(raw)

    def erp(raw, channel=None):
        calls["erp"] += 1
        return real_erp(raw, channel)

    def spectrum(*args, **kwargs):
        calls["spectrum"] += 1
        raise AssertionError("the spectrum is read from the upload's")

    def read(*args, **kwargs):
        opened.append(real_read(*args, **kwargs))
        return opened[-1]

    monkeypatch.setattr(analysis, "topography_data", topography)
    monkeypatch.setattr(analysis, "erp_with_bands", erp)
    monkeypatch.setattr(analysis, "power_spectrum", spectrum)
    monkeypatch.setattr(mne.io, "read_raw_fif", read)
    first = admin_client.get(f"/recordings/{stored.pk}/?t=0").content.decode()
    second = admin_client.get(f"/recordings/{stored.pk}/?t=10&from=100&to=300").content.decode()
    assert "Raw signal, 0.0–10.0 s" in first and "Raw signal, 10.0–20.0 s" in second
    assert calls == {"topography": 0, "erp": 0, "spectrum": 0}  # stored at upload
    assert stored.report["views"]["topography"]["classes"]
    assert opened and not any(raw.preload for raw in opened)  # never loaded whole
    # the averages at another channel are computed for it, once; the rest are not
    for _ in range(2):
        page = admin_client.get(f"/recordings/{stored.pk}/?channel=Pz").content.decode()
        assert "µV (Pz)" in page
    assert calls == {"topography": 0, "erp": 1, "spectrum": 0}


def test_a_report_stored_before_the_present_figures_is_shown_in_their_shape(admin_client, stored):
    """A session stored with the old report (pooled average, fixed-window topography,
    quality rows without reasons) gets the present figures computed once from its file, and
    its channel quality judged again from the stored SDs, saying so."""
    from django.core.cache import cache

    cache.clear()
    report = dict(stored.report)
    rows = [{"channel": r["channel"], "std_uv": r["std_uv"], "verdict": "ok"}
            for r in report["channel_quality"]]  # fmt: skip
    rows[0]["std_uv"] = 4 * sorted(r["std_uv"] for r in rows)[len(rows) // 2]  # 4x the median
    report["channel_quality"] = rows
    report.pop("quality_summary")
    report["views"] = {
        "erp": {"channels": ["Cz", "Fz", "C3"], "times_ms": [0.0], "error_uv": [1.0]},
        "spectrum": {"freqs": [1.0], "channel": "Pz", "channel_db": [0.0], "median_db": [0.0]},
        "topography": {
            "window_ms": [200, 400],
            "points": [{"name": "Cz", "x": 0, "y": 0, "uv": 1}],
        },
    }
    Recording.objects.filter(pk=stored.pk).update(report=report)
    html = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    assert "commission (n=" in html and "mean of Fz, Cz" in html
    assert "ErrP topography, 200 to 400 ms" in html and 'class="colour-bar-tick"' in html
    assert "line noise was not measured" in html
    first = rows[0]["channel"]
    assert f'data-channel="{first}" data-verdict="noisy"' in html
    import statistics

    ratio = rows[0]["std_uv"] / statistics.median(r["std_uv"] for r in rows)
    assert ratio > 3.5 and f"SD {ratio:.1f}× the median channel" in html


def test_the_format_of_each_csv_dialect_is_named(admin_client, client, tmp_path):
    from eeg.io import write_recording
    from eeg.simulate import cohort, simulate_session

    token = rig_create_token(name="bench")[1]
    shown = {}
    for dialect, seed in (("openvibe", 4), ("brainflow", 5)):
        raw = simulate_session(cohort(5)[0], "maze", 12, seed=seed, pause=2.0)
        path = write_recording(tmp_path / f"S01_{dialect}.csv", raw, dialect)
        files = {"file": SimpleUploadedFile(path.name, path.read_bytes())}
        sidecar = path.with_name(path.name.replace(".csv", ".markers.json"))
        if sidecar.exists():
            files["markers"] = SimpleUploadedFile("codes.json", sidecar.read_bytes())
        response = client.post(
            "/api/recordings/",
            {**files, "subject": "S01", "game": "maze"},
            HTTP_AUTHORIZATION=f"Token {token}",
        )
        assert response.status_code == 201, response.content
        page = admin_client.get(f"/recordings/{response.json()['id']}/").content.decode()
        shown[dialect] = page.split('<span id="file-format">')[1].split("</span>")[0]
    assert shown == {"openvibe": "OpenViBE CSV", "brainflow": "BrainFlow CSV"}


def test_the_original_downloads_byte_for_byte(admin_client, stored, maze_fif):
    response = admin_client.get(f"/recordings/{stored.pk}/original")
    assert b"".join(response.streaming_content) == maze_fif.read_bytes()


def test_selected_sessions_export_as_an_eeg_bids_dataset(admin_client, stored, tmp_path):
    response = admin_client.post("/recordings/export-bids/", {"recording": [stored.pk]})
    assert response.status_code == 200
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    names = set(archive.namelist())
    assert "errp-lab-bids/dataset_description.json" in names
    assert "errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.edf" in names
    events = archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_events.tsv").decode()
    assert events.count("sap/v1") == 24
    header = events.splitlines()[0].split("\t")
    assert {"trial_type", "value", "state", "action", "next_state", "outcome"} <= set(header)
    sidecar = json.loads(archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.json"))
    assert sidecar["PowerLineFrequency"] == "n/a"  # not configured here: not guessed
    from errp.testing import bids_validator_command as validator_command

    if validator_command() is not None:  # the official validator (make test installs it)
        import subprocess

        archive.extractall(tmp_path)
        done = subprocess.run(
            [*validator_command(), str(tmp_path / "errp-lab-bids"), "--format", "json"],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        issues = json.loads(done.stdout)["issues"]["issues"]
        assert [i for i in issues if i["severity"] == "error"] == []


def test_the_line_frequency_and_reference_of_an_export_are_the_labs_settings(
    admin_client, stored, settings
):
    settings.RECORDINGS_LINE_FREQ_HZ = 60.0
    settings.RECORDINGS_EEG_REFERENCE = "linked mastoids"
    response = admin_client.post("/recordings/export-bids/", {"recording": [stored.pk]})
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    sidecar = json.loads(archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.json"))
    assert sidecar["PowerLineFrequency"] == 60.0 and sidecar["EEGReference"] == "linked mastoids"


def test_two_codes_that_bids_would_merge_stay_two_subjects_and_no_file_is_left(
    admin_client, client, stored, maze_fif, settings
):
    import json
    from pathlib import Path

    import mne

    raw = mne.io.read_raw_fif(maze_fif, preload=True, verbose="error")
    raw.info["description"] = "another person"
    # another session, not a copy (one session is stored once, whatever its bytes)
    raw.apply_function(lambda x: x + 5e-6, picks="eeg")
    other = Path(settings.FILE_UPLOAD_TEMP_DIR) / "S-01_maze_raw.fif"
    raw.save(other, verbose="error", overwrite=True)
    response = post_recording(client, other, rig_create_token(name="bench")[1], subject="S-01")
    assert response.status_code == 201, response.content
    other.unlink()
    before = set(Path(settings.FILE_UPLOAD_TEMP_DIR).rglob("*"))
    ids = [stored.pk, response.json()["id"]]
    response = admin_client.post("/recordings/export-bids/", {"recording": ids})
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    subjects = {n.split("/")[1] for n in archive.namelist() if n.count("/") >= 2 and "/sub-" in n}
    assert len(subjects) == 2 and "sub-S01" in subjects  # S01 and S-01 stay two people
    # the platform's own metadata is under sourcedata/, where BIDS validators leave it alone
    mapping = json.loads(archive.read("errp-lab-bids/sourcedata/errp-lab.json"))["subjects"]
    assert mapping["S01"] == "sub-S01" and mapping["S-01"] in subjects - {"sub-S01"}
    assert set(Path(settings.FILE_UPLOAD_TEMP_DIR).rglob("*")) == before  # nothing left


def test_exporting_nothing_is_a_clear_400(admin_client):
    response = admin_client.post("/recordings/export-bids/", {})
    assert response.status_code == 400 and b"select at least one" in response.content


def test_a_session_whose_stored_file_is_gone_still_shows_what_is_known(
    admin_client, stored, settings
):
    from pathlib import Path

    (Path(settings.MEDIA_ROOT) / stored.normalised.name).unlink()
    response = admin_client.get(f"/recordings/{stored.pk}/")
    assert response.status_code == 200
    page = response.content.decode()
    assert 'id="unreadable"' in page and "could not be read" in page
    assert stored.sha256 in page and "Channel quality" in page


def test_an_original_gone_from_storage_is_a_styled_404(admin_client, stored, settings):
    from pathlib import Path

    (Path(settings.MEDIA_ROOT) / stored.original.name).unlink()
    response = admin_client.get(f"/recordings/{stored.pk}/original")
    page = response.content.decode()
    assert response.status_code == 404 and "no longer in storage" in page
    assert '<header class="topbar">' in page


def test_the_session_page_says_where_the_recording_comes_from(admin_client, stored):
    """A session written by the simulator says so, with the simulator's parameters read
    from the file, on the page where its figures are read."""
    page = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    row = page.split('id="provenance">', 1)[1].split("</td>", 1)[0]
    simulator = stored.provenance["simulator"]
    assert "simulated" in row and "the file says so" in row
    assert f"seed {simulator['seed']}" in row and f"subject {simulator['subject']}" in row
    Recording.objects.filter(pk=stored.pk).update(simulated=False, provenance={"source": "none"})
    row = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    row = row.split('id="provenance">', 1)[1].split("</td>", 1)[0]
    assert row.startswith("recorded") and "simulated" not in row


@pytest.mark.parametrize(
    "query", ["game=chess", "format=exe", "game=maze%00", "format=FIF", "game=%3Cscript%3E"]
)
def test_a_list_filter_that_cannot_be_used_is_a_styled_400(admin_client, query):
    response = admin_client.get(f"/recordings/?{query}")
    assert response.status_code == 400
    page = response.content.decode()
    assert "<html" in page.lower() and "not one of" in page and "<script>" not in page


def test_the_list_does_not_load_the_session_reports(admin_client, stored):
    from recordings.selectors import recording_list

    (row,) = recording_list()
    assert {"report", "signal_sketch"} <= row.get_deferred_fields()
    assert admin_client.get("/recordings/").status_code == 200
