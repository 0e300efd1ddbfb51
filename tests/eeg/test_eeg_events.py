"""Events of any dataset: matching, validation naming the event, decoding external files.

Every file is written here with MNE's own writers (FIF ``raw.save``, ``mne.export`` to EDF and
BrainVision) from a simulated oddball EEG whose "error" events carry an evoked response.
"""

from __future__ import annotations

import mne
import numpy as np
import pytest

from eeg.decoding import ErrPDecoder
from eeg.evaluation import cross_validate
from eeg.events import (
    EventMapping,
    event_counts,
    event_names,
    file_events,
    task_from_filename,
)
from eeg.io import RecordingError, read_recording
from eeg.preprocessing import PreprocessingSettings, epochs_from_events


def oddball_raw(sfreq=250.0, n_events=120, *, error="target", correct="standard", seed=0,
                n_channels=6, amp=10e-6, stim=False):  # fmt: skip
    """Simulated EEG (AR(1) background + white noise, ~µV) with one event a second; error
    events (25 %) carry a P300-like response (10 µV peak at 0.3 s, fronto-central gradient).

    ``stim``: the events as codes on a ``STI 014`` stim channel instead of annotations
    (``error`` / ``correct`` must then be integers)."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    n = int((n_events + 3.0) * sfreq)
    data = lfilter([1.0], [1, -0.95], rng.standard_normal((n_channels, n)), axis=1) * 2e-6
    data += rng.standard_normal((n_channels, n)) * 2e-6
    onsets = 1.5 + np.arange(n_events) + rng.uniform(-0.1, 0.1, n_events)
    is_error = rng.random(n_events) < 0.25
    t = np.arange(int(0.8 * sfreq)) / sfreq
    wave = amp * (np.exp(-(((t - 0.3) / 0.05) ** 2)) - 0.6 * np.exp(-(((t - 0.2) / 0.03) ** 2)))
    pattern = np.linspace(1.0, 0.2, n_channels)
    for onset, err in zip(onsets, is_error, strict=True):
        if err:
            i = int(round(onset * sfreq))
            data[:, i : i + len(t)] += pattern[:, None] * wave[None]
    names = [f"EEG{i:02d}" for i in range(n_channels)]
    if stim:
        codes = np.zeros((1, n))
        for onset, err in zip(onsets, is_error, strict=True):
            i = int(round(onset * sfreq))
            codes[0, i : i + 5] = int(error if err else correct)
        info = mne.create_info([*names, "STI 014"], sfreq, ["eeg"] * n_channels + ["stim"])
        return mne.io.RawArray(np.vstack([data, codes]), info, verbose="error")
    raw = mne.io.RawArray(data, mne.create_info(names, sfreq, "eeg"), verbose="error")
    desc = [error if e else correct for e in is_error]
    raw.set_annotations(mne.Annotations(onsets, np.zeros(n_events), desc))
    return raw


# --------------------------------------------------------------------------- matching rules
@pytest.mark.parametrize(
    ("pattern", "description", "matches"),
    [
        ("Stimulus/S 96", "Stimulus/S 96", True),  # exactly as the file has it
        ("S 96", "Stimulus/S 96", True),  # without the BrainVision type
        ("S 1", "Stimulus/S  1", True),  # MNE's padding collapsed
        ("96", "Stimulus/S 96", True),  # a number: a BrainVision stimulus
        ("96", "Response/R 96", False),  # ... never a response of that number
        ("R 96", "Response/R 96", True),
        ("96", "96", True),  # numeric annotation / stim code
        ("96", "096", True),
        ("96", "196", False),
        ("S 1*", "Stimulus/S 12", True),  # glob on the short name
        ("S 1*", "Stimulus/S  2", False),
        ("Stim*/S 9?", "Stimulus/S 96", True),
        ("target", "Target", False),  # case-sensitive
        ("targ", "target", False),  # no prefix matching without *
    ],
)
def test_pattern_rules(pattern, description, matches):
    mapping = EventMapping(error=(pattern,), correct=("never-matches-anything",))
    assert (mapping.label_of(description) == 1) is matches


def test_event_names_of_a_brainvision_stimulus():
    assert event_names("Stimulus/S  6") == (["Stimulus/S  6", "S 6", "6"], [6])
    assert event_names("Response/R  6") == (["Response/R  6", "R 6"], [])
    assert event_names("target") == (["target"], [])


def test_mapping_validation_and_round_trip():
    m = EventMapping.parse(" Stimulus/S 96, S 97 ", "S 1*")
    assert m.error == ("Stimulus/S 96", "S 97") and m.correct == ("S 1*",)
    assert EventMapping.from_dict(m.to_dict()) == m
    with pytest.raises(ValueError, match="--error-events: no event code"):
        EventMapping.parse(" , ", "a")
    with pytest.raises(ValueError, match="'x' is given both as an error and as a correct"):
        EventMapping(error=("x",), correct=("y", "x"))
    with pytest.raises(ValueError, match="EventMapping.correct: at least one"):
        EventMapping(error=("x",), correct=())
    with pytest.raises(ValueError, match="an event mapping is"):
        EventMapping.from_dict({"error": ["x"]})


def test_task_from_filename():
    assert task_from_filename("/d/sub-01_ses-2_task-oddball_run-1_eeg.vhdr") == "oddball"
    assert task_from_filename("recording.fif") == "custom"


# --------------------------------------------------------------------------- the file's events
def test_file_events_skip_bad_spans_and_read_stim_channels():
    raw = oddball_raw(n_events=20, error=96, correct=1, stim=True, seed=1)
    raw.set_annotations(mne.Annotations([0.1, 0.5], [0.2, 0.0], ["BAD_blink", "EDGE boundary"]))
    events = file_events(raw)
    assert {d for _, d in events} == {"96", "1"} and len(events) == 20
    counts = event_counts(raw)
    assert sum(counts.values()) == 20 and list(counts)[0] == "1"  # the most frequent first
    first = min(o for o, _ in events)
    assert 1.35 < first < 1.65  # seconds from the first sample


def test_biosemi_status_channel_keeps_the_trigger_bits():
    raw = oddball_raw(n_events=10, error=96, correct=1, stim=True, seed=2)
    data = raw.get_data()
    data[-1] += 1 << 16  # BioSemi's "CMS in range" bit, set throughout
    info = mne.create_info([*raw.ch_names[:-1], "Status"], raw.info["sfreq"],
                           ["eeg"] * (len(raw.ch_names) - 1) + ["stim"])  # fmt: skip
    status = mne.io.RawArray(data, info, verbose="error")
    assert set(event_counts(status)) == {"96", "1"}
    assert sum(event_counts(status).values()) == 10


def test_sap_markers_are_counted_per_game_and_outcome(small_raw):
    counts = event_counts(small_raw)
    assert all(k.startswith("sap/v1 game=maze o=") for k in counts)
    assert sum(counts.values()) == 40
    # a mapping on an ErrP Lab recording: globs over the marker text work, and an unknown
    # code lists the markers grouped, not one line per SAP
    ep = epochs_from_events(
        small_raw, EventMapping.parse("sap/v1 * o=commission", "sap/v1 * o=correct")
    )
    assert (
        set(ep.y.tolist()) == {0, 1}
        and len(ep)
        == counts.get("sap/v1 game=maze o=commission", 0) + counts["sap/v1 game=maze o=correct"]
    )
    with pytest.raises(RecordingError, match=r"its events: 'sap/v1 game=maze o=correct' x \d+"):
        epochs_from_events(small_raw, EventMapping.parse("target", "sap/v1 *"))


def test_unknown_event_names_it_and_lists_the_files_events(tmp_path):
    path = tmp_path / "sub-01_task-oddball_eeg.fif"
    oddball_raw(n_events=40).save(path, verbose="error")
    raw = read_recording(path)
    with pytest.raises(RecordingError) as info:
        epochs_from_events(raw, EventMapping(error=("targt",), correct=("standard",)))
    message = str(info.value)
    assert "error event 'targt' matches no event of the file" in message
    assert str(path) in message
    n_target = sum(d == "target" for _, d in file_events(raw))
    assert f"'target' x {n_target}" in message and "'standard' x" in message


def test_overlapping_classes_name_the_event(tmp_path):
    raw = oddball_raw(n_events=40)
    with pytest.raises(
        RecordingError, match="event 'target' matches error code 't\\*' and correct code '\\*'"
    ):
        epochs_from_events(raw, EventMapping(error=("t*",), correct=("*",)))


def test_a_class_without_epochs_is_an_error():
    raw = oddball_raw(n_events=40)
    # every error event too close to the end for an 80-s window: no error epoch
    with pytest.raises(
        RecordingError,
        match=r"the error class \('target'\) has no epochs: its \d+ event\(s\) have no complete epoch",
    ):
        epochs_from_events(raw, EventMapping(error=("target",), correct=("standard",)),
                           PreprocessingSettings(tmin=0.0, tmax=80.0))  # fmt: skip


def test_epochs_of_events_carry_task_labels_and_metadata(tmp_path):
    path = tmp_path / "sub-01_task-oddball_eeg.fif"
    raw = oddball_raw(n_events=40)
    raw.save(path, verbose="error")
    ep = epochs_from_events(read_recording(path), EventMapping.parse("target", "standard"))
    truth = [1 if d == "target" else 0 for _, d in file_events(raw)]
    assert ep.task == "oddball" and ep.tasks == ["oddball"] and ep.saps == []
    assert ep.y.tolist() == truth and len(ep) == 40
    assert ep.X.shape == (40, 6, 201)  # 0-0.8 s at 250 Hz, both ends
    meta = ep.metadata()
    assert list(meta.columns) == ["task", "event", "error", "onset"]
    assert (meta["event"] == "target").sum() == sum(truth)
    epochs = ep.to_mne()
    assert len(epochs["error"]) == sum(truth)
    sub = ep.subset(ep.y == 1)
    assert len(sub.events) == sum(truth) and sub.task == "oddball"
    named = epochs_from_events(read_recording(path), EventMapping.parse("target", "standard"),
                               task="p300")  # fmt: skip
    assert named.tasks == ["p300"]
    with pytest.raises(ValueError, match="task name"):
        epochs_from_events(raw, EventMapping.parse("target", "standard"), task="bad task!")


# --------------------------------------------------------------------------- decode each format
def _write(kind, tmp_path):
    if kind == "fif":
        path = tmp_path / "oddball_raw.fif"
        oddball_raw(seed=2).save(path, verbose="error")
        return path, EventMapping.parse("target", "standard")
    if kind == "fif-stim":
        path = tmp_path / "oddball_stim_raw.fif"
        oddball_raw(seed=3, error=96, correct=1, stim=True).save(path, verbose="error")
        return path, EventMapping.parse("96", "1")
    if kind == "edf":
        path = tmp_path / "oddball.edf"
        raw = oddball_raw(seed=4, error="96", correct="1")
        mne.export.export_raw(path, raw, fmt="edf", verbose="error")
        return path, EventMapping.parse("96", "1")
    if kind == "bdf":
        path = tmp_path / "oddball.bdf"
        _write_bdf_plus(path, oddball_raw(seed=6, error="96", correct="1"))
        return path, EventMapping.parse("96", "1")
    path = tmp_path / "oddball.vhdr"
    raw = oddball_raw(seed=5, error="Stimulus/S 96", correct="Stimulus/S  1")
    mne.export.export_raw(path, raw, fmt="brainvision", verbose="error")
    return path, EventMapping.parse("96", "S 1")


def _write_bdf_plus(path, raw):
    """A BDF+ (24-bit) file with TAL annotations, written by EDFlib (the EDF+/BDF+ reference
    writer; MNE cannot write BDF), µV, one-second data records."""
    from EDFlib.edfwriter import EDFwriter

    sfreq = int(raw.info["sfreq"])
    data = raw.get_data() * 1e6
    n_sec = data.shape[1] // sfreq
    writer = EDFwriter(str(path), EDFwriter.EDFLIB_FILETYPE_BDFPLUS, len(raw.ch_names))
    for i, name in enumerate(raw.ch_names):
        writer.setSampleFrequency(i, sfreq)
        writer.setPhysicalMaximum(i, 3000.0)
        writer.setPhysicalMinimum(i, -3000.0)
        writer.setDigitalMaximum(i, 8388607)
        writer.setDigitalMinimum(i, -8388608)
        writer.setPhysicalDimension(i, "uV")
        writer.setSignalLabel(i, name)
    for sec in range(n_sec):
        for i in range(len(raw.ch_names)):
            assert (
                writer.writeSamples(np.ascontiguousarray(data[i, sec * sfreq : (sec + 1) * sfreq]))
                == 0
            )
    for onset, desc in zip(raw.annotations.onset, raw.annotations.description, strict=True):
        writer.writeAnnotation(int(round(onset * 10000)), -1, str(desc))
    assert writer.close() == 0


@pytest.mark.parametrize("kind", ["fif", "fif-stim", "edf", "bdf", "brainvision"])
def test_external_files_decode_with_a_mapping(kind, tmp_path):
    path, mapping = _write(kind, tmp_path)
    ep = epochs_from_events(read_recording(path), mapping)
    assert len(ep) == 120 and 20 < int(ep.y.sum()) < 45
    r = cross_validate(ep.X, ep.y, n_splits=4, seed=0, decoder=ErrPDecoder(alpha_grid=()))
    assert r["auc"] > 0.8  # chance is 0.5
    shuffled = np.random.default_rng(0).permutation(ep.y)
    r0 = cross_validate(ep.X, shuffled, n_splits=4, seed=0, decoder=ErrPDecoder(alpha_grid=()))
    assert r0["auc"] < 0.7
