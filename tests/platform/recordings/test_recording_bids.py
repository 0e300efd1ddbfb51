"""The BIDS export never merges two subjects into one folder: not two codes that lose the
same characters (``S-07`` / ``S_07`` / ``S07``), not a code built to look like another's
hashed label, not two codes that differ only in case (one folder on macOS and Windows)."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import pytest

from recordings.bids import bids_subject_labels
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

# a code equal to the label the old rule gave S-07 (its letters and digits + 6 hex digits)
LOOKALIKE = "S07" + hashlib.sha256(b"S-07").hexdigest()[:6]
LOOKALIKE_X = "S07x" + hashlib.sha256(b"S-07").hexdigest()[:6]


@pytest.mark.parametrize(
    "codes",
    [
        ["S07", "S-07", "S_07", "s07", "S-0-7"],
        ["S-07", LOOKALIKE, LOOKALIKE_X, "S07"],
        ["s07", "S07"],  # only case apart: neither may keep the other's folder
        [f"P{i:02d}" for i in range(40)] + [f"p{i:02d}" for i in range(40)] + ["P-01", "P_01"],
    ],
    ids=["punctuation", "lookalike-hashes", "case-only", "many"],
)
def test_labels_are_distinct_ignoring_case_and_bids_valid(codes):
    labels = bids_subject_labels(codes)
    assert set(labels) == set(codes)
    folded = [label.lower() for label in labels.values()]
    assert len(set(folded)) == len(codes), labels
    assert all(label.isascii() and label.isalnum() for label in labels.values()), labels


def test_a_code_that_is_already_a_label_keeps_it_when_nothing_else_folds_onto_it():
    labels = bids_subject_labels(["S07", "S-07", LOOKALIKE_X])
    assert labels["S07"] == "S07" and labels[LOOKALIKE_X] == LOOKALIKE_X
    assert labels["S-07"] not in (LOOKALIKE_X, "S07")
    # the same codes in another order or with others beside them keep their labels
    assert bids_subject_labels(["S07", "Z9", "S07"])["S07"] == "S07"


@pytest.mark.django_db
def test_an_export_of_lookalike_subjects_writes_one_folder_each(
    admin_client, client, maze_fif, tmp_path
):
    import mne

    token = rig_create_token(name="bids")[1]
    raw = mne.io.read_raw_fif(maze_fif, preload=True, verbose="error")
    ids = []
    for i, code in enumerate(["S07", "s07", "S-07", LOOKALIKE_X]):
        raw.info["description"] = f"person {i}"
        # another session, not a copy (one session is stored once, whatever its bytes)
        raw.apply_function(lambda x: x + 5e-6, picks="eeg")
        path = tmp_path / f"{i}_raw.fif"
        raw.save(path, verbose="error", overwrite=True)
        response = post_recording(client, path, token, subject=code)
        assert response.status_code == 201, response.content
        ids.append(response.json()["id"])
    response = admin_client.post("/recordings/export-bids/", {"recording": ids})
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    folders = {Path(n).parts[1] for n in archive.namelist() if Path(n).parts[1:2] != ("sourcedata",)
               and len(Path(n).parts) > 2}  # fmt: skip
    assert len({f.lower() for f in folders}) == 4, folders
    mapping = json.loads(archive.read("errp-lab-bids/sourcedata/errp-lab.json"))["subjects"]
    assert len({label.lower() for label in mapping.values()}) == 4
    assert mapping[LOOKALIKE_X] == f"sub-{LOOKALIKE_X}"  # a label already: kept
    assert mapping["S07"] != "sub-S07" != mapping["s07"]  # case apart: neither takes the folder
