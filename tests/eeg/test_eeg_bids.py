"""EEG-BIDS datasets (eeg.bids): outcome events with stable codes, the SAP fields as
described columns, power line and reference as given (n/a, never guessed), the producer's
metadata under sourcedata/, and a dataset the official validator passes (when installed:
``pip install bids-validator-deno``, which ``make test`` does)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from eeg.bids import (
    EXTRA_COLUMNS,
    OUTCOME_CODES,
    finish_dataset,
    write_bids_recording,
)
from eeg.io import saps_from_raw
from eeg.simulate import cohort, simulate_session
from errp.testing import bids_validator_command as validator_command


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("bids") / "ds"
    raws = {}
    for i, (subject, game) in enumerate((("S01", "maze"), ("S01", "catch"), ("S02", "maze"))):
        raw = simulate_session(cohort(5)[int(subject[-1]) - 1], game, 24, seed=10 + i)
        raws[(subject, game)] = raw
        write_bids_recording(
            raw,
            root,
            subject=subject,
            task=game,
            run=1,
            line_freq=60.0 if subject == "S01" else None,
            reference="Cz",
        )
    finish_dataset(
        root, name="test", readme="test dataset\n", source_metadata={"recordings": [1, 2, 3]}
    )
    return root, raws


def _events(root: Path, subject: str, game: str) -> pd.DataFrame:
    path = root / f"sub-{subject}" / "eeg" / f"sub-{subject}_task-{game}_run-1_events.tsv"
    return pd.read_csv(path, sep="\t", dtype={"state": str, "next_state": str})


def test_trial_type_is_the_outcome_with_the_same_codes_in_every_file(dataset):
    root, raws = dataset
    for (subject, game), raw in raws.items():
        events = _events(root, subject, game)
        saps = saps_from_raw(raw)
        assert len(events) == len(saps)
        assert list(events["trial_type"]) == [s.outcome for s in saps]
        assert all(events["value"] == events["trial_type"].map(OUTCOME_CODES))
        assert list(events["state"]) == [":".join(map(str, s.state)) for s in saps]
        assert list(events["action"]) == [s.action for s in saps]
        # events sit on the sample grid: within half a sample of the marker's onset
        half = 0.5 / raw.info["sfreq"] + 1e-9
        assert all(abs(e - s.onset) <= half for e, s in zip(events["onset"], saps, strict=True))


def test_every_extra_column_and_every_level_is_described(dataset):
    root, _ = dataset
    sidecar = json.loads((root / "sub-S01/eeg/sub-S01_task-maze_run-1_events.json").read_text())
    for column in EXTRA_COLUMNS:
        assert sidecar[column]["Description"], column
    assert set(sidecar["trial_type"]["Levels"]) == set(OUTCOME_CODES)
    assert sidecar["value"]["Levels"] == {str(c): n for n, c in OUTCOME_CODES.items()}


def test_line_frequency_and_reference_are_what_was_given_never_guessed(dataset):
    root, _ = dataset
    given = json.loads((root / "sub-S01/eeg/sub-S01_task-maze_run-1_eeg.json").read_text())
    unknown = json.loads((root / "sub-S02/eeg/sub-S02_task-maze_run-1_eeg.json").read_text())
    assert given["PowerLineFrequency"] == 60.0 and given["EEGReference"] == "Cz"
    assert unknown["PowerLineFrequency"] == "n/a"


def test_the_producers_metadata_is_under_sourcedata_not_at_the_root(dataset):
    root, _ = dataset
    assert json.loads((root / "sourcedata/errp-lab.json").read_text()) == {"recordings": [1, 2, 3]}
    assert not (root / "errp-lab.json").exists()
    assert {p.name for p in root.glob("*.json")} <= {
        "dataset_description.json",
        "participants.json",
    }


@pytest.mark.skipif(
    validator_command() is None,
    reason="the BIDS validator is not installed (pip install bids-validator-deno)",
)
def test_the_official_validator_finds_no_error(dataset):
    root, _ = dataset
    done = subprocess.run(
        [*validator_command(), str(root), "--format", "json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    report = json.loads(done.stdout)
    errors = [i for i in report["issues"]["issues"] if i["severity"] == "error"]
    assert errors == [], errors


def test_errp_simulate_writes_bids_through_the_same_writer(tmp_path):
    errp = Path(sys.executable).parent / "errp"
    done = subprocess.run(
        [str(errp), "simulate", "--subjects", "1", "--games", "wobble", "--n-actions", "12", "--format", "bids", "--line-freq", "50", "--out", str(tmp_path), "--quiet", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    events = _events_plain(tmp_path / "sub-S01/eeg/sub-S01_task-wobble_events.tsv")
    assert set(events["trial_type"]) <= set(OUTCOME_CODES) and len(events) == 12
    assert (tmp_path / "dataset_description.json").exists()
    assert (tmp_path / "sourcedata/sub-S01_params.json").exists()  # not data: kept out of the tree
    if validator_command() is not None:
        report = subprocess.run(
            [*validator_command(), str(tmp_path), "--format", "json"],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert [
            i for i in json.loads(report.stdout)["issues"]["issues"] if i["severity"] == "error"
        ] == []


def _events_plain(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, sep="\t")
