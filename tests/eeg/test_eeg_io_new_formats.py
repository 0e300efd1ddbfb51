"""EEGLAB (.set with its .fdt, and single-file), GDF and BioSemi BDF: files other labs write,
built here with their own events (numeric triggers, ``S 96``), read on their samples,
decoded with an event mapping, and refused with a clear error when their headers lie."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from eeg.io import RecordingError, read_recording
from eeg.io.references import REFERENCE_OUTSIDE
from tests.eeg.external_files import (
    events,
    oddball,
    signals,
    write_bdf,
    write_eeglab,
    write_gdf,
    write_gdf2,
)

SFREQ = 256


def _eeglab_fdt(path, *args, **kw):
    return write_eeglab(path, *args, fdt=True, **kw)


def _eeglab_single(path, *args, **kw):
    return write_eeglab(path, *args, fdt=False, **kw)


BUILDERS = {
    "a.gdf": write_gdf,
    "v2.gdf": write_gdf2,
    "a.bdf": write_bdf,
    "a.set": _eeglab_fdt,
    "single.set": _eeglab_single,
}


def _onsets(raw) -> list[tuple[int, str]]:
    """``(sample, event)`` of a recording's events as :mod:`eeg.events` reads them."""
    from eeg.events import file_events

    sfreq = raw.info["sfreq"]
    return [(int(round(t * sfreq)), d) for t, d in file_events(raw)]


@pytest.mark.parametrize("name", list(BUILDERS))
def test_events_come_back_on_their_samples(tmp_path, name):
    data, names = signals(4, SFREQ, seconds=20)
    codes = ("S 96", "S 1") if name.endswith(".set") else (96, 1)
    evts = events(data.shape[1], SFREQ, codes=codes, n=15)
    raw = read_recording(BUILDERS[name](tmp_path / name, data, SFREQ, names, evts))
    assert raw.info["sfreq"] == SFREQ and raw.n_times == data.shape[1]
    eeg = raw.get_data(picks="eeg")
    assert eeg.shape == data.shape
    tolerance = {".gdf": 500e-6 / 32767, ".bdf": 262143e-6 / 8388607, ".set": 1e-11}
    np.testing.assert_allclose(eeg, data, rtol=0, atol=tolerance[Path(name).suffix])
    assert _onsets(raw) == [(s, str(c)) for s, c in evts]


def _run(argv, capsys):
    from eeg.cli import add_decode_parser

    parser = argparse.ArgumentParser(prog="errp")
    add_decode_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    ("name", "codes", "error", "correct"),
    [
        ("sub-01_task-oddball_eeg.gdf", (768, 769), "768", "769"),
        ("v2.gdf", (33, 34), "33", "34"),
        ("sub-01_task-oddball_eeg.bdf", (96, 1), "96", "1"),
        ("sub-01_task-oddball_eeg.set", ("S 96", "S  1"), "S 96", "S*1"),
        ("single.set", ("target", "standard"), "target", "standard"),
    ],
)
def test_decode_cv_with_the_files_own_events(tmp_path, capsys, name, codes, error, correct):
    data, names, evts = oddball(SFREQ, seed=len(name), codes=codes)
    path = BUILDERS.get(name, BUILDERS["a" + Path(name).suffix])(
        tmp_path / name, data, SFREQ, names, evts
    )
    code, out, err = _run(["decode", "cv", str(path), "--error-events", error,
                           "--correct-events", correct, "--band", "1", "10", "--folds", "4",
                           "--alpha", "0.001", "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    result = json.loads(out)["results"][0]
    n_errors = sum(c == codes[0] for _, c in evts)
    assert result["n_epochs"] == len(evts) and 0 < n_errors < len(evts)
    assert result["auc"] > 0.75


# ------------------------------------------------------------------------- hostile EEGLAB
def _set(tmp_path, **kw):
    data, names = signals(4, SFREQ, seconds=10)
    evts = events(data.shape[1], SFREQ, codes=("S 96", "S 1"), n=5)
    return write_eeglab(tmp_path / "a.set", data, SFREQ, names, evts, **kw)


@pytest.mark.parametrize("remove", ["a.fdt", "both", "renamed"])
def test_a_set_whose_fdt_is_missing(tmp_path, remove):
    path = _set(tmp_path, data_field="other.fdt" if remove != "a.fdt" else None)
    fdt = tmp_path / "a.fdt"
    if remove == "renamed":
        fdt.rename(tmp_path / "third.fdt")
    else:
        fdt.unlink()
    with pytest.raises(RecordingError, match=r"a\.set: data file (other|a)\.fdt is missing"):
        read_recording(path)


@pytest.mark.parametrize("cut", [1, 4 * 4, None])
def test_a_set_whose_fdt_is_short_or_long(tmp_path, cut):
    path = _set(tmp_path)
    fdt = tmp_path / "a.fdt"
    content = fdt.read_bytes()
    fdt.write_bytes(content[:-cut] if cut else content + b"\0" * 16)
    expected = 4 * 10 * SFREQ * 4
    with pytest.raises(RecordingError, match=rf"holds {len(fdt.read_bytes())} bytes; .* "
                                             rf"4 channels x {10 * SFREQ} float32 samples "
                                             rf"\({expected} bytes\)"):  # fmt: skip
        read_recording(path)


@pytest.mark.parametrize(
    "name", ["../outside.fdt", "/etc/passwd", "sub/a.fdt", "..", " a.fdt", "a.fdt/"]
)
def test_a_set_whose_data_field_points_elsewhere(tmp_path, name):
    """The refusal is the same whether the named file exists or not (a prober learns
    nothing), and nothing outside is opened."""
    inner = tmp_path / "upload"
    inner.mkdir()
    (inner / "sub").mkdir()
    path = _set(inner, data_field=name)
    (tmp_path / "outside.fdt").write_bytes((inner / "a.fdt").read_bytes())
    (inner / "sub" / "a.fdt").write_bytes((inner / "a.fdt").read_bytes())
    message = REFERENCE_OUTSIDE.format(field="EEG.data")
    with pytest.raises(RecordingError) as caught:
        read_recording(path)
    assert caught.value.problem == message
    (tmp_path / "outside.fdt").unlink()
    with pytest.raises(RecordingError) as again:
        read_recording(path)
    assert again.value.problem == message


@pytest.mark.parametrize(
    ("field", "value", "problem"),
    [
        ("trials", 2, r"an epoched EEGLAB file \(2 trials\)"),
        ("nbchan", 0, "nbchan 0 is not a channel count"),
        ("pnts", 0, "pnts 0 is not a sample count"),
    ],
)
def test_a_set_with_a_lying_header(tmp_path, field, value, problem):
    import scipy.io

    path = _set(tmp_path)
    mat = {k: v for k, v in scipy.io.loadmat(path, appendmat=False).items() if k[:2] != "__"}
    mat[field] = value
    scipy.io.savemat(path, mat, appendmat=False)
    with pytest.raises(RecordingError, match=problem):
        read_recording(path)


@pytest.mark.parametrize("content", [b"MATLAB 5.0 MAT-file" + b"\0" * 200, b"\x89PNG" * 50, b"x"])
def test_a_set_that_is_not_a_mat_file(tmp_path, content):
    path = tmp_path / "a.set"
    path.write_bytes(content)
    with pytest.raises(RecordingError, match="a.set: cannot read EEGLAB"):
        read_recording(path)


# --------------------------------------------------------------------- hostile GDF and BDF
@pytest.mark.parametrize(
    ("field", "problem"),
    [
        (30, r"truncated: header declares 30 data records, the file holds 20\.0\d"),
        (19, "bytes after the 19 data records the header declares are not an event table"),
        (10, "bytes after the 10 data records the header declares are not an event table"),
        (0, "the header declares 0 data records"),
        (-1, "the header declares -1 data records"),
    ],
)
@pytest.mark.parametrize("writer", [write_gdf, write_gdf2], ids=["GDF 1.25", "GDF 2.20"])
def test_a_gdf_whose_header_lies_about_its_records(tmp_path, field, problem, writer):
    data, names = signals(4, SFREQ, seconds=20)
    evts = events(data.shape[1], SFREQ, codes=(96, 1), n=10)
    path = writer(tmp_path / "a.gdf", data, SFREQ, names, evts, n_records_field=field)
    with pytest.raises(RecordingError, match=problem):
        read_recording(path)


@pytest.mark.parametrize("sample", [20 * SFREQ, 20 * SFREQ + 1, 10**9])
def test_a_gdf_with_an_event_outside_its_data(tmp_path, sample):
    data, names = signals(4, SFREQ, seconds=20)
    evts = [(SFREQ, 96), (sample, 1)]
    path = write_gdf(tmp_path / "a.gdf", data, SFREQ, names, evts)
    with pytest.raises(RecordingError, match=r"1 event\(s\) of the event table lie outside"):
        read_recording(path)


@pytest.mark.parametrize(
    ("kw", "problem"),
    [
        ({"n_records_field": 30}, "truncated: header declares 30 data records, the file holds 20.00"),
        ({"n_records_field": 19}, "holds 20.00 data records of the size the header declares, not 19"),
        ({"samples_field": 300}, "truncated: header declares 20 data records, the file holds 17.07"),
        ({"samples_field": 100}, "holds 51.20 data records of the size the header declares, not 20"),
    ],
)  # fmt: skip
def test_a_bdf_whose_header_lies_about_its_samples(tmp_path, kw, problem):
    data, names = signals(4, SFREQ, seconds=20)
    evts = events(data.shape[1], SFREQ, codes=(96, 1), n=10)
    path = write_bdf(tmp_path / "a.bdf", data, SFREQ, names, evts, **kw)
    with pytest.raises(RecordingError, match=problem):
        read_recording(path)


@pytest.mark.parametrize(
    ("latency", "problem"),
    [
        (float("nan"), "1 of the 5 events of the .set have no latency in the data"),
        (10 * SFREQ + 1.0, "1 of the 5 events of the .set have no latency in the data"),
        (10 * SFREQ * 3.0, r"1 marker\(s\) lie outside the data"),
        (-300.0, "cannot read EEGLAB"),
    ],
)
def test_a_set_event_without_a_latency_in_the_data_is_refused(tmp_path, latency, problem):
    """MNE leaves such an event out with a warning at most: no marker may vanish."""
    import scipy.io

    path = _set(tmp_path)
    mat = {k: v for k, v in scipy.io.loadmat(path, appendmat=False).items() if k[:2] != "__"}
    mat["event"][0][-1]["latency"] = np.array([[latency]])  # 1-based samples
    scipy.io.savemat(path, mat, appendmat=False)
    with pytest.raises(RecordingError, match=problem):
        read_recording(path)
