"""``errp simulate`` / ``errp decode`` handlers, driven through a parser built here."""

from __future__ import annotations

import argparse
import json

import pytest

from eeg.cli import add_decode_parser, add_simulate_parser


def run(argv, capsys):
    parser = argparse.ArgumentParser(prog="errp")
    sub = parser.add_subparsers(dest="command")
    add_simulate_parser(sub)
    add_decode_parser(sub)
    args = parser.parse_args(argv)
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("sim")


@pytest.fixture(scope="module")
def simulated(sim_dir):
    import argparse as ap

    parser = ap.ArgumentParser()
    sub = parser.add_subparsers()
    add_simulate_parser(sub)
    args = parser.parse_args(["simulate", "--out", str(sim_dir), "--games", "maze,catch", "--subjects", "1",
                              "--n-actions", "150", "--json", "--quiet"])  # fmt: skip
    assert args.func(args) == 0
    return sorted(sim_dir.glob("sub-S01/*_eeg.fif"))


def test_simulate_writes_files_and_params(sim_dir, simulated, capsys):
    assert [p.name for p in simulated] == [
        "sub-S01_game-catch_eeg.fif",
        "sub-S01_game-maze_eeg.fif",
    ]
    params = json.loads((sim_dir / "sub-S01" / "sub-S01_params.json").read_text())
    assert (
        params["format"] == "errp-simulated-subject/v1" and params["params"]["subject_id"] == "S01"
    )
    code, out, _ = run(["simulate", "--out", str(sim_dir / "bv"), "--games", "wobble", "--subjects", "1",
                        "--n-actions", "20", "--format", "brainvision", "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0
    files = json.loads(out)["files"]
    assert files[0]["path"].endswith("_eeg.vhdr") and files[0]["n_saps"] == 20


def test_decode_cv_json(simulated, capsys):
    code, out, _ = run(
        ["decode", "cv", *map(str, simulated), "--folds", "4", "--json", "--quiet"], capsys
    )
    assert code == 0
    res = json.loads(out)["results"]
    assert len(res) == 2 and all(0.6 < r["auc"] <= 1 for r in res)


def test_decode_zeroshot_fit_apply(simulated, tmp_path, capsys):
    catch, maze = simulated
    code, out, _ = run(
        ["decode", "zeroshot", "--train", str(catch), "--test", str(maze), "--json", "--quiet"],
        capsys,
    )
    assert code == 0 and json.loads(out)["results"][0]["auc"] > 0.6
    model = tmp_path / "m.errp.npz"
    code, out, _ = run(
        ["decode", "fit", str(catch), "--out", str(model), "--json", "--quiet"], capsys
    )
    assert code == 0 and model.exists() and json.loads(out)["games"] == ["catch"]
    code, out, _ = run(["decode", "apply", str(model), str(maze), "--json", "--quiet"], capsys)
    assert code == 0
    res = json.loads(out)["results"][0]
    assert res["n_saps"] == 150 and res["auc_vs_oracle"] > 0.6
    assert res["saps"][0]["marker"].startswith("sap/v1 game=maze")
    code, out, _ = run(["decode", "apply", str(model), str(maze), "--quiet"], capsys)
    assert code == 0 and "SAPs decoded as ErrP" in out


def test_bad_input_says_file_and_problem(tmp_path, simulated, capsys):
    code, out, err = run(["decode", "cv", "missing.fif"], capsys)
    assert code == 2 and out == "" and "missing.fif: no such file" in err
    junk = tmp_path / "junk.errp.npz"
    junk.write_text("{}")
    code, _, err = run(["decode", "apply", str(junk), str(simulated[0])], capsys)
    assert code == 2 and "junk.errp.npz: not an ErrP Lab model file" in err
    code, _, err = run(["simulate", "--out", str(tmp_path), "--games", "pong"], capsys)
    assert code == 2 and "unknown game(s) pong" in err
    code, _, err = run(["decode"], capsys)
    assert code == 2 and "choose one of" in err
    code, _, err = run(["decode", "cv", str(simulated[0]), "--folds", "1"], capsys)
    assert code == 2 and "--folds" in err


def test_json_output_is_json_only_whatever_a_reader_prints(tmp_path, capsys):
    """MNE's BrainVision reader prints to stdout; with --json that goes to stderr."""
    import mne

    code, out, _ = run(["simulate", "--out", str(tmp_path), "--games", "maze", "--subjects", "1",
                        "--n-actions", "120", "--format", "brainvision", "--json", "--quiet"],
                       capsys)  # fmt: skip
    assert code == 0
    vhdr = json.loads(out)["files"][0]["path"]
    previous = mne.set_log_level("INFO", return_old_level=True)  # the reader then talks
    try:
        code, out, err = run(["decode", "cv", vhdr, "--folds", "3", "--json", "--quiet"], capsys)
    finally:
        mne.set_log_level(previous)
    assert code == 0
    assert json.loads(out)["results"][0]["n_epochs"] > 0  # stdout parses, whole
    assert "vhdr" in err or "sfreq" in err  # what MNE said went to stderr


def test_python_dash_m_errp_runs_the_command():
    import subprocess
    import sys

    from errp import __version__

    result = subprocess.run(
        [sys.executable, "-m", "errp", "--version"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0 and result.stdout.strip() == f"errp {__version__}"


def test_every_decode_option_says_what_it_does():
    parser = argparse.ArgumentParser(prog="errp")
    add_decode_parser(parser.add_subparsers(dest="command"))
    decode = parser._subparsers._group_actions[0].choices["decode"]
    for name, sub in decode._subparsers._group_actions[0].choices.items():
        for action in sub._actions:
            if action.dest != "help":
                assert action.help, f"errp decode {name}: {action.option_strings or action.dest}"


# --------------------------------------------------------------------------- a lab's own data
def _oddball_files(folder):
    """An oddball session written as BrainVision (S codes) and as EDF (numeric codes) and a
    second task as FIF ("target"/"standard"), each by MNE's writers."""
    import importlib.util
    from pathlib import Path

    import mne

    spec = importlib.util.spec_from_file_location(
        "events_helpers", Path(__file__).with_name("test_eeg_events.py")
    )
    helpers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(helpers)
    vhdr = folder / "sub-01_task-oddball_eeg.vhdr"
    mne.export.export_raw(
        vhdr, helpers.oddball_raw(seed=7, error="Stimulus/S 96", correct="Stimulus/S  1"),
        fmt="brainvision", verbose="error",
    )  # fmt: skip
    edf = folder / "sub-01_task-cursor_eeg.edf"
    mne.export.export_raw(edf, helpers.oddball_raw(seed=8, error="96", correct="1"), fmt="edf",
                          verbose="error")  # fmt: skip
    fif = folder / "sub-01_task-flanker_eeg.fif"
    helpers.oddball_raw(seed=9).save(fif, verbose="error")
    return vhdr, edf, fif


@pytest.fixture(scope="module")
def oddball(tmp_path_factory):
    return _oddball_files(tmp_path_factory.mktemp("oddball"))


def test_decode_events_lists_counts(oddball, capsys):
    vhdr, edf, _ = oddball
    code, out, _ = run(["decode", "events", str(vhdr), str(edf), "--json"], capsys)
    assert code == 0
    files = json.loads(out)["files"]
    events = {e["event"]: e["count"] for e in files[0]["events"]}
    assert set(events) == {"Stimulus/S 96", "Stimulus/S  1"} and sum(events.values()) == 120
    assert {e["event"] for e in files[1]["events"]} == {"96", "1"}
    assert files[0]["sfreq"] == 250.0 and len(files[0]["eeg_channels"]) == 6
    code, out, _ = run(["decode", "events", str(edf)], capsys)
    assert code == 0 and "  96" in out and "count  event" in out


def test_decode_cv_with_a_mapping_and_settings_in_json(oddball, capsys):
    vhdr, edf, _ = oddball
    code, out, err = run(["decode", "cv", str(vhdr), "--error-events", "96", "--correct-events", "S 1",
                          "--band", "1", "10", "--window", "0", "0.7", "--baseline", "none",
                          "--folds", "4", "--alpha", "0.001", "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    payload = json.loads(out)
    r = payload["results"][0]
    assert r["auc"] > 0.8 and r["n_epochs"] == 120 and r["tasks"] == ["oddball"]
    pre = payload["preprocessing"]
    assert (pre["l_freq"], pre["h_freq"], pre["tmin"], pre["tmax"], pre["baseline"]) == (
        1,
        10,
        0,
        0.7,
        None,
    )
    assert payload["events"] == {"error": ["96"], "correct": ["S 1"]}
    assert payload["decoder"]["alpha"] == 0.001 and payload["decoder"]["alpha_grid"] == []
    assert payload["decoder"]["classifier"] == "paper"
    code, out, err = run(["decode", "cv", str(edf), "--error-events", "96", "--correct-events", "1",
                          "--classifier", "lr", "--C", "1", "--channels", "EEG00,EEG01,EEG02",
                          "--ts-metric", "riemann",
                          "--nfilter", "2", "--folds", "4", "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    payload = json.loads(out)
    assert payload["results"][0]["auc"] > 0.75 and payload["channels"] == [
        "EEG00",
        "EEG01",
        "EEG02",
    ]
    assert payload["decoder"]["classifier"] == "lr" and payload["decoder"]["nfilter"] == 2
    assert payload["decoder"]["ts_metric"] == "riemann"
    assert payload["results"][0]["tasks"] == ["cursor"]


def test_decode_fit_apply_keep_the_settings_and_the_mapping(oddball, tmp_path, capsys):
    from eeg.models import load_model

    vhdr, _, _ = oddball
    model = tmp_path / "odd.errp.npz"
    code, out, err = run(["decode", "fit", str(vhdr), "--out", str(model), "--error-events", "S 96",
                          "--correct-events", "S 1", "--task", "p300", "--band", "1", "12",
                          "--channels", "EEG00,EEG01,EEG02,EEG03", "--classifier", "lr",
                          "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["tasks"] == ["p300"] and json.loads(out)["games"] == []
    meta = load_model(model).metadata_
    assert meta["settings"]["classifier"] == "lr" and meta["preprocessing"]["h_freq"] == 12
    assert meta["ch_names"] == ["EEG00", "EEG01", "EEG02", "EEG03"]
    assert meta["provenance"]["events"] == {"error": ["S 96"], "correct": ["S 1"]}
    # apply: the model's band, channels and mapping (the file has no sap/v1 marker)
    code, out, err = run(["decode", "apply", str(model), str(vhdr), "--json", "--quiet"], capsys)
    assert code == 0, err
    res = json.loads(out)["results"][0]
    assert res["n_saps"] == 120 and res["auc_vs_oracle"] > 0.8
    assert res["saps"][0]["event"] in ("Stimulus/S 96", "Stimulus/S  1")
    assert {"decision", "p_errp", "label", "onset"} <= set(res["saps"][0])


def test_zeroshot_between_tasks_with_their_own_codes(oddball, capsys):
    vhdr, edf, fif = oddball
    code, out, err = run(["decode", "zeroshot", "--train", str(fif), "--test", str(vhdr), str(edf),
                          "--error-events", "target", "--correct-events", "standard",
                          "--test-error-events", "96", "--test-correct-events", "1,S 1",
                          "--alpha", "0.001", "--json", "--quiet"], capsys)  # fmt: skip
    # every code must match an event of every file: the .edf has no "S 1"
    assert code == 2 and "cursor_eeg.edf: correct event 'S 1' matches no event" in err
    code, out, err = run(["decode", "zeroshot", "--train", str(fif), "--test", str(vhdr), str(edf),
                          "--error-events", "target", "--correct-events", "standard",
                          "--test-error-events", "96", "--test-correct-events", "1",
                          "--alpha", "0.001", "--json", "--quiet"], capsys)  # fmt: skip
    assert code == 0, err
    payload = json.loads(out)
    assert payload["train_tasks"] == ["flanker"]
    assert [r["tasks"] for r in payload["results"]] == [["oddball"], ["cursor"]]
    assert all(r["auc"] > 0.8 for r in payload["results"])


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--error-events", "97", "--correct-events", "S 1"],
         "error event '97' matches no event of the file; its events: 'Stimulus/S  1' x"),
        (["--error-events", "S*", "--correct-events", "S 1"],
         "event 'Stimulus/S  1' matches error code 'S*' and correct code 'S 1': the classes overlap"),
        (["--error-events", "96"], "--error-events needs --correct-events too"),
        (["--error-events", "96", "--correct-events", "96"], "'96' is given both as an error"),
        ([], "no ErrP Lab sap/v1 marker; say which of its events are errors"),
        (["--task", "x"], "--task names recordings decoded with --error-events"),
    ],
)  # fmt: skip
def test_bad_mappings_exit_non_zero_naming_the_event(oddball, capsys, extra, message):
    vhdr, _, _ = oddball
    code, out, err = run(["decode", "cv", str(vhdr), "--folds", "3", "--quiet", *extra], capsys)
    assert code == 2 and "AUC" not in out and message in err, err
    if message.startswith(("error event", "event", "no ErrP")):  # the file's problem: named
        assert f"{vhdr}: " in err  # the file the user gave (not the BrainVision data file)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--band", "10", "1"], "--band: need 0 < LO < HI"),
        (["--band", "1", "200"], "--band HI 200 Hz must be below the Nyquist frequency (125 Hz"),
        (["--window", "0.8", "0"], "--window: need T0 < T1"),
        (["--baseline", "0.1"], "--baseline: give T0 T1 with T0 < T1"),
        (["--channels", "EEG00,Cz"], "--channels: channels not in the recording: Cz"),
        (["--channels", "EEG00,EEG00"], "--channels: EEG00 given twice"),
        (["--classifier", "lr", "--alpha", "0.01"], "--alpha applies to the other classifier"),
        (["--C-grid", "1,2"], "--C-grid applies to the other classifier"),
        (["--nfilter", "0"], "--nfilter: nfilter must be an integer >= 1"),
        (["--nelec", "1"], "--nelec: nelec must be an integer >= 2"),
        (["--alpha", "-1"], "--alpha: alpha must be a finite number > 0"),
    ],
)
def test_bad_decoder_settings_name_the_option(oddball, capsys, extra, message):
    _, edf, _ = oddball
    code, out, err = run(["decode", "cv", str(edf), "--error-events", "96", "--correct-events", "1",
                          "--folds", "3", "--quiet", *extra], capsys)  # fmt: skip
    assert code == 2 and out == "" and message in err, err


def test_bad_grid_is_refused_by_the_parser(oddball, capsys):
    _, edf, _ = oddball
    with pytest.raises(SystemExit) as info:
        run(["decode", "cv", str(edf), "--alpha-grid", "0.1,x"], capsys)
    assert (
        info.value.code == 2
        and "--alpha-grid takes comma-separated numbers" in capsys.readouterr().err
    )


def test_training_files_of_another_sampling_rate_are_refused_by_name(simulated, tmp_path, capsys):
    import mne

    catch, maze = simulated
    slower = tmp_path / "slower_raw.fif"
    mne.io.read_raw_fif(maze, preload=True, verbose="error").resample(128).save(
        slower, verbose="error"
    )
    code, out, err = run(
        ["decode", "fit", str(catch), str(slower), "--out", str(tmp_path / "m.errp.npz")], capsys
    )
    assert code == 2 and out == ""
    assert "slower_raw.fif: channels / sampling rate differ from" in err
    assert "training files must match" in err and not (tmp_path / "m.errp.npz").exists()
