"""Bad options of ``errp rig`` are refused by name, with status 2, before anything starts."""

import pytest

from errp.cli import main

OUT = ["--subject", "S01", "--out", "never-written.fif"]


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["observe", "--game", "maze", *OUT, "--interval", "0"], "--interval"),
        (["observe", "--game", "maze", *OUT, "--pause", "-1"], "--pause"),
        (["observe", "--game", "maze", *OUT, "--p-err", "1.5"], "--p-err"),
        (["observe", "--game", "maze", *OUT, "--n-actions", "0"], "--n-actions"),
        (["observe", "--game", "maze", *OUT, "--duration", "-5"], "--duration"),
        (["observe", "--game", "maze", *OUT, "--lsl-timeout", "-1"], "--lsl-timeout"),
        (["observe", "--game", "maze", *OUT, "--upload", "ftp://lab"], "--upload"),
        (["virtual-subject", "--subject", "S01", "--latency", "-3"], "--latency"),
        (["virtual-subject", "--subject", "S01", "--duration", "0"], "--duration"),
        (
            [
                "train",
                "--method",
                "full-access",
                "--game",
                "maze",
                "--model",
                "m.errp.npz",
                *OUT,
                "--max-episodes",
                "0",
            ],
            "--max-episodes",
        ),  # fmt: skip
    ],
)
def test_a_bad_option_is_named_and_nothing_starts(argv, named, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exited:
        main(["rig", *argv])
    assert exited.value.code == 2
    assert f"argument {named}" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # no recording, no continuous file
