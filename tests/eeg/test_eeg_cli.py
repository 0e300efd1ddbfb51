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
