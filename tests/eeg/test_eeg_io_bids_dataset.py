"""A BIDS EEG dataset folder for ``errp decode``: each recording with its events.tsv and
channels.tsv (the dataset's word on events and channel types), built here; hostile
side-cars and symbolic links out of the folder refused naming the file and the line."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pytest

from eeg.io import RecordingError, read_recording
from eeg.io.bids_dataset import bids_recordings
from tests.eeg.external_files import oddball, write_bdf

SFREQ = 256


def _edf(path: Path, data, names, evts) -> Path:
    """An EDF+ by MNE's export whose own annotations are numeric codes (the events.tsv names
    them otherwise)."""
    import mne

    raw = mne.io.RawArray(data, mne.create_info(names, float(SFREQ), "eeg"), verbose="error")
    raw.set_annotations(
        mne.Annotations([s / SFREQ for s, _ in evts], [0.0] * len(evts), [str(c) for _, c in evts])
    )
    mne.export.export_raw(path, raw, fmt="edf", verbose="error")
    return path


def _tsvs(base: Path, names, evts, *, extra_channel=None, status=None, types=None):
    """``<base>_events.tsv`` (onset, duration, sample, trial_type, value) and
    ``<base>_channels.tsv`` beside a recording."""
    label = {96: "target", 1: "standard"}
    lines = ["onset\tduration\tsample\ttrial_type\tvalue"]
    lines += [f"{s / SFREQ:.6f}\t0\t{s}\t{label[c]}\t{c}" for s, c in evts]
    base.with_name(base.name + "_events.tsv").write_text("\n".join(lines) + "\n")
    rows = ["name\ttype\tunits\tstatus"]
    for name in [*names, *([extra_channel] if extra_channel else [])]:
        kind = (types or {}).get(name, "EEG")
        rows.append(f"{name}\t{kind}\tuV\t{(status or {}).get(name, 'good')}")
    base.with_name(base.name + "_channels.tsv").write_text("\n".join(rows) + "\n")


def _dataset(root: Path) -> Path:
    """Two subjects: an EDF (sub-01) and a BioSemi BDF with a Status channel (sub-02, session
    1), events named target / standard in their tables only."""
    (root / "dataset_description.json").write_text('{"Name": "oddball", "BIDSVersion": "1.9"}')
    for sub, ses, writer in (("01", None, _edf), ("02", "1", write_bdf)):
        folder = root / f"sub-{sub}" / (f"ses-{ses}" if ses else "") / "eeg"
        folder.mkdir(parents=True)
        data, names, evts = oddball(SFREQ, n_events=80, seed=int(sub), codes=(96, 1))
        stem = f"sub-{sub}_" + (f"ses-{ses}_" if ses else "") + "task-oddball"
        ext = ".edf" if writer is _edf else ".bdf"
        if writer is _edf:
            _edf(folder / f"{stem}_eeg{ext}", data, names, evts)
            _tsvs(folder / stem, names, evts, status={"Oz": "bad"})
        else:
            write_bdf(folder / f"{stem}_eeg{ext}", data, SFREQ, names, evts)
            _tsvs(folder / stem, names, evts, extra_channel="Status", types={"Status": "TRIG"})
    (root / "sub-01" / "eeg" / "notes.txt").write_text("not a recording")
    return root


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return _dataset(tmp_path_factory.mktemp("bids"))


def test_the_recordings_of_a_dataset(dataset):
    found = bids_recordings(dataset)
    assert [p.name for p in found] == [
        "sub-01_task-oddball_eeg.edf",
        "sub-02_ses-1_task-oddball_eeg.bdf",
    ]
    assert bids_recordings(dataset / "sub-02") == found[1:]


def test_each_recording_takes_its_events_and_channels_from_its_tables(dataset):
    from eeg.events import file_events

    edf, bdf = bids_recordings(dataset)
    raw = read_recording(edf)
    assert set(raw.annotations.description) == {"target", "standard"}  # not the EDF's 96 / 1
    assert raw.info["bads"] == ["Oz"]
    _, _, evts = oddball(SFREQ, n_events=80, seed=1, codes=(96, 1))
    samples = np.round(raw.annotations.onset * SFREQ).astype(int)
    assert samples.tolist() == [s for s, _ in evts]
    raw = read_recording(bdf)
    assert raw.get_channel_types(["Status"]) == ["misc"]  # listed by the table: once, not twice
    assert len(file_events(raw)) == 80


def _run(argv, capsys):
    from eeg.cli import add_decode_parser

    parser = argparse.ArgumentParser(prog="errp")
    add_decode_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_errp_decode_cv_on_the_dataset_folder(dataset, capsys):
    code, out, err = _run(["decode", "cv", str(dataset), "--error-events", "target",
                           "--correct-events", "standard", "--band", "1", "10", "--folds", "4",
                           "--alpha", "0.001", "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    results = json.loads(out)["results"]
    assert len(results) == 2
    assert all(r["n_epochs"] == 80 and r["tasks"] == ["oddball"] for r in results)
    assert all(r["auc"] > 0.75 for r in results)


# ------------------------------------------------------------------------------ hostile
def _copy(dataset: Path, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(dataset, tmp_path / "ds", symlinks=True))


@pytest.mark.parametrize("where", ["file", "folder", "subject"])
def test_a_symbolic_link_out_of_the_dataset_is_refused(dataset, tmp_path, where):
    root = _copy(dataset, tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "sub-09_task-oddball_eeg.edf").write_bytes(b"0" * 10)
    eeg = root / "sub-01" / "eeg"
    link = {
        "file": eeg / "sub-01_task-stolen_eeg.edf",
        "folder": eeg / "more",
        "subject": root / "sub-09",
    }[where]
    target = outside / "sub-09_task-oddball_eeg.edf" if where == "file" else outside
    os.symlink(target, link)
    with pytest.raises(RecordingError, match="a symbolic link that leads outside the dataset"):
        bids_recordings(root)


def test_a_symbolic_link_inside_the_dataset_is_followed_as_a_file(dataset, tmp_path):
    root = _copy(dataset, tmp_path)
    eeg = root / "sub-01" / "eeg"
    os.symlink(eeg / "notes.txt", eeg / "readme.txt")
    assert len(bids_recordings(root)) == 2


@pytest.mark.parametrize("target", ["/etc/passwd", "../../../outside.tsv", "/dev/zero"])
def test_an_events_table_that_links_out_is_refused(dataset, tmp_path, target):
    root = _copy(dataset, tmp_path)
    (tmp_path / "outside.tsv").write_text("onset\ttrial_type\n1\ttarget\n")
    events = root / "sub-01" / "eeg" / "sub-01_task-oddball_events.tsv"
    events.unlink()
    os.symlink(target, events)
    with pytest.raises(RecordingError, match="symbolic link that leads outside"):
        read_recording(root / "sub-01" / "eeg" / "sub-01_task-oddball_eeg.edf")


@pytest.mark.parametrize(
    ("table", "content", "problem"),
    [
        ("events", "onset\ttrial_type\n999\ttarget\n", r"line 2: event 'target' at 999 s lies outside"),
        ("events", "onset\ttrial_type\n-1\ttarget\n", "lies outside the data"),
        ("events", "onset\ttrial_type\nsoon\ttarget\n", r"line 2: onset/sample 'soon' is not a number"),
        ("events", "onset\ttrial_type\n1\tn/a\n", "line 2 names no event"),
        ("events", "onset\ttrial_type\n1\ttarget\textra\n", "line 2 has 3 columns, the header 2"),
        ("events", "duration\ttrial_type\n1\ttarget\n", "no 'onset' column"),
        ("events", "onset\ttrial_type\n" + "1\t" + "x" * 70_000 + "\n", "a line longer than"),
        ("channels", "name\ttype\nFz\tEEG\nNose\tEEG\n", "names channel 'Nose', which the data"),
        ("channels", "name\ttype\nFz\tEEG\n", "does not list the data file's channel 'Cz'"),
        ("channels", "name\ttype\nFz\tLASER\nCz\tEEG\nPz\tEEG\nOz\tEEG\nC3\tEEG\nC4\tEEG\n",
         "channel 'Fz' has unknown type 'LASER'"),
        ("channels", "name\tunits\nFz\tuV\n", "needs 'name' and 'type' columns"),
    ],
)  # fmt: skip
def test_a_lying_side_car_is_refused_naming_it(dataset, tmp_path, table, content, problem):
    root = _copy(dataset, tmp_path)
    side = root / "sub-01" / "eeg" / f"sub-01_task-oddball_{table}.tsv"
    side.write_text(content)
    with pytest.raises(RecordingError, match=problem) as caught:
        read_recording(root / "sub-01" / "eeg" / "sub-01_task-oddball_eeg.edf")
    assert caught.value.path == str(side)


@pytest.mark.parametrize("make", ["empty", "file", "no eeg folder"])
def test_a_folder_without_recordings_is_refused(tmp_path, capsys, make):
    root = tmp_path / "ds"
    root.mkdir()
    if make == "file":
        (root / "sub-01_task-x_eeg.edf").write_bytes(b"0")  # not in sub-*/eeg/
    elif make == "no eeg folder":
        (root / "sub-01" / "anat").mkdir(parents=True)
        (root / "sub-01" / "anat" / "sub-01_T1w_eeg.edf").write_bytes(b"0")
    with pytest.raises(RecordingError, match="no EEG recording in the folder"):
        bids_recordings(root)
    with pytest.raises(SystemExit) as caught:
        _run(["decode", "cv", str(root), "--error-events", "a", "--correct-events", "b"], capsys)
    assert caught.value.code == 2
    assert "no EEG recording in the folder" in capsys.readouterr().err


def test_errp_labs_own_bids_export_keeps_its_sap_markers(tmp_path, capsys):
    """``errp simulate --format bids``: the EDF's sap/v1 markers stay the events (its
    events.tsv, one outcome per row, is derived from them), so the folder decodes as is."""
    from eeg.cli import add_simulate_parser
    from eeg.io.base import saps_from_raw

    parser = argparse.ArgumentParser(prog="errp")
    add_simulate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["simulate", "--subjects", "1", "--games", "maze", "--n-actions",
                              "60", "--format", "bids", "--seed", "3", "--out",
                              str(tmp_path / "sim"), "--quiet"])  # fmt: skip
    assert args.func(args) == 0
    capsys.readouterr()  # what the writer printed
    (recording,) = bids_recordings(tmp_path / "sim")
    assert len(saps_from_raw(read_recording(recording))) == 60
    code, out, err = _run(["decode", "cv", str(tmp_path / "sim"), "--folds", "3", "--json",
                           "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["results"][0]["n_epochs"] == 60
