"""``errp upload`` against a running platform (issue 22): the same simulated session as FIF
and as BrainVision is stored once; a dataset's own events go with a mapping and a task."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ERRP = Path(sys.executable).parent / "errp"
pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def _errp_upload(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ERRP), "upload", *args], capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    from eeg.simulate import cohort, simulate_session

    return simulate_session(cohort(5)[2], "wobble", 20, seed=23, pause=2.0)


def test_the_second_format_of_a_session_is_refused_as_a_copy_of_the_first(
    daphne_server, session, tmp_path
):
    from eeg.io import write_brainvision
    from recordings.models import Recording
    from recordings.services import rig_create_token

    fif = tmp_path / "S03_wobble_raw.fif"
    session.save(fif, verbose="error")
    header = write_brainvision(tmp_path / "S03_wobble.vhdr", session)
    token = rig_create_token(name="bench-22")[1]
    common = ["--server", daphne_server, "--token", token, "--subject", "S03"]
    first = _errp_upload(str(fif), *common, "--json")
    assert first.returncode == 0, first.stderr
    stored = json.loads(first.stdout)[0]
    assert stored["status"] == 201 and stored["simulated"] is True
    again = _errp_upload(str(header), *common)
    assert again.returncode == 0, again.stderr
    assert f"already on the server as recording {stored['id']}" in again.stdout
    assert "this session was uploaded before" in again.stdout
    assert Recording.objects.filter(subject__code="S03", game="wobble").count() == 1


def test_a_datasets_own_events_need_the_mapping_and_go_with_it(daphne_server, session, tmp_path):
    import mne

    from eeg.io import saps_from_raw
    from eeg.simulate import cohort, simulate_session
    from recordings.models import Recording
    from recordings.services import rig_create_token

    raw = simulate_session(cohort(5)[2], "wobble", 20, seed=24, pause=2.0)
    saps = saps_from_raw(raw)
    raw.set_annotations(
        mne.Annotations(
            [s.onset for s in saps], [0.0] * len(saps),
            ["target" if s.is_error else "standard" for s in saps],
        )
    )  # fmt: skip
    raw.info["description"] = "an oddball of another lab"
    path = tmp_path / "sub-S04_task-oddball_eeg.fif"
    raw.save(path, verbose="error")
    token = rig_create_token(name="bench-22b")[1]
    common = ["--server", daphne_server, "--token", token]
    refused = _errp_upload(str(path), *common)
    assert refused.returncode == 1
    assert "no_markers" in refused.stderr and "'target' x" in refused.stderr
    half = _errp_upload(str(path), *common, "--error-events", "target")
    assert half.returncode == 2 and "--correct-events" in half.stderr
    stored = _errp_upload(
        str(path), *common, "--error-events", "target", "--correct-events", "standard",
        "--task", "oddball", "--no-simulated", "--json",
    )  # fmt: skip
    assert stored.returncode == 0, stored.stderr
    body = json.loads(stored.stdout)[0]
    assert body["task"] == "oddball" and body["subject"] == "S04"
    recording = Recording.objects.get(pk=body["id"])
    assert recording.event_mapping == {"error": ["target"], "correct": ["standard"]}
    assert recording.n_markers == len(saps) and recording.simulated is False
