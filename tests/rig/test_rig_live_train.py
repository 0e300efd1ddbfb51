"""``errp rig train``: the BDQN agent learns live from the decoded EEG of a virtual subject.

Two real processes on loopback LSL: ``errp rig virtual-subject`` (a simulated observer's EEG,
reacting to the marker stream) and ``errp rig train`` (the agent on a tiny maze: start (1,5),
target (1,7) of the paper's layout, 6-step episodes, an action every 0.85 s), which decodes
each action's epoch online, feeds the label to the agent, saves the session and uploads it
to the platform (Daphne) through the outbox.
"""

import json
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from eeg.simulate import cohort

ERRP = Path(sys.executable).parent / "errp"
pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]
INTERVAL = 0.85


def _train_args(model, out, eeg, markers, *extra):
    return [
        str(ERRP), "rig", "train", "--method", "full-access", "--game", "maze",
        "--model", str(model), "--board", "LSL", "--lsl-stream", eeg,
        "--lsl-markers", markers, "--display", "none", "--interval", str(INTERVAL),
        "--pause", "1", "--max-episodes", "3", "--max-episode-steps", "6", "--start", "1,5",
        "--target", "1,7", "--success-window", "2", "--seed", "3", "--subject", "S02",
        "--out", str(out), "--label-stream", "none", "--no-progress", *extra,
    ]  # fmt: skip


def test_live_full_access_training_with_a_virtual_subject(daphne_server, model_path, tmp_path):
    from recordings.models import Recording
    from recordings.services import rig_create_token

    token = rig_create_token(name="bench-live")[1]
    eeg, markers = f"vs-eeg-{uuid.uuid4().hex[:8]}", f"train-markers-{uuid.uuid4().hex[:8]}"
    truth = tmp_path / "truth.jsonl"
    subject = subprocess.Popen(
        [str(ERRP), "rig", "virtual-subject", "--subject", "S02", "--name", eeg,
         "--markers", markers, "--seed", "5", "--duration", "90", "--truth", str(truth)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    out = tmp_path / "s02_train_raw.fif"
    try:
        run = subprocess.run(
            _train_args(model_path, out, eeg, markers, "--upload", daphne_server, f"--token={token}",
                        "--outbox", str(tmp_path / "outbox"), "--wait-for-consumer", "10"),
            capture_output=True, text=True, timeout=150,
        )  # fmt: skip
    finally:
        subject.terminate()
        subject.wait(timeout=10)
    assert run.returncode == 0, run.stderr[-3000:]

    labels = json.loads((tmp_path / "s02_train_raw.labels.json").read_text())
    result = json.loads((tmp_path / "s02_train_raw.training" / "result.json").read_text())
    (r,) = result["runs"]
    n = len(labels["labels"])
    # every env step of the agent was one action shown, labelled and counted as a query
    assert n == r["env_steps"] == r["queries"] == sum(r["steps"]) and 3 <= n <= 18
    assert result["settings"]["feedback"]["kind"] == "live"
    assert 1 <= len(r["returns"]) <= 3 and r["info"]["n_errp"] == sum(
        x["errp"] for x in labels["labels"]
    )
    onsets = np.array([x["onset_clock"] for x in labels["labels"]])
    assert np.all(np.diff(onsets) > INTERVAL - 0.02)  # one action per interval, never faster
    assert max(x["latency_s"] for x in labels["labels"]) < 0.5  # each label before the next action

    # the recording: one SAP annotation per action, one label annotation beside each
    import mne

    from eeg.io import saps_from_raw
    from eeg.markers import format_marker

    raw = mne.io.read_raw_fif(out, verbose="error")
    saps = saps_from_raw(raw)
    assert [s.to_dict() | {"onset": None} for s in saps] == [
        x["sap"] | {"onset": None} for x in labels["labels"]
    ]
    # online labels == offline decoding of the recorded file by the same path
    from rig.model_source import load_online_model
    from rig.replay import decode_recording

    offline = decode_recording(raw.load_data(), load_online_model(model_path))
    assert [lab.errp for lab in offline] == [x["errp"] for x in labels["labels"]]
    np.testing.assert_allclose(
        [lab.decision for lab in offline], [x["decision"] for x in labels["labels"]], atol=1e-6
    )
    errp_ann = [d for d in raw.annotations.description if d.startswith("errp/v1 ")]
    assert [int(d.split()[1] == "errp=1") for d in errp_ann] == [
        x["errp"] for x in labels["labels"]
    ]
    # the virtual subject reacted to every action the rig showed
    reacted = [json.loads(line) for line in truth.read_text().splitlines()]
    assert [rec["text"] for rec in reacted] == [format_marker(s) for s in saps]

    # uploaded through the outbox, accepted by the platform
    assert "stored as recording" in run.stdout, run.stderr[-2000:]
    recording = Recording.objects.get()
    assert recording.n_markers == n and recording.game == "maze"


def test_a_model_for_another_sampling_rate_is_refused_before_the_session(model_path, tmp_path):
    # BrainFlow's synthetic board streams at 250 Hz; the model was trained at 125 Hz
    out = tmp_path / "never_raw.fif"
    args = _train_args(model_path, out, "unused", f"m-{uuid.uuid4().hex[:8]}")
    args[args.index("LSL")] = "SYNTHETIC"
    run = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "trained at 125 Hz, the stream is at 250 Hz" in run.stderr
    assert not out.exists() and not list(tmp_path.glob("never*"))


def test_saved_outputs_keep_undecodable_actions_apart(tmp_path):
    """An action whose epoch could not be decoded (errp -1) is listed as undecoded, gets no
    label annotation, and the labels file stays a valid stored-session feedback source."""
    import mne

    from eeg.simulate import simulate_recording
    from games.observed_agent import observation_session
    from rig.live_train import LiveRecord, LiveTrainingResult, save_training_outputs
    from rl.feedback import StoredSessionFeedback

    saps = observation_session("maze", n_actions=5, seed=1, pause=1.0, interval=1.0)
    out = tmp_path / "s_raw.fif"
    simulate_recording(cohort(5)[1], saps, seed=2).save(out, verbose="error")
    nan = float("nan")
    records = [
        LiveRecord(s, 100.0 + i, -1 if i == 2 else i % 2, nan if i == 2 else 0.6, 0.1, 0.02, 0.0)
        for i, s in enumerate(saps)
    ]
    paths = save_training_outputs(out, LiveTrainingResult(None, records), subject="S02")
    data = json.loads(paths["labels"].read_text())
    assert len(data["labels"]) == 4 and len(data["undecoded"]) == 1
    assert data["undecoded"][0]["sap"]["step"] == saps[2].step
    source = StoredSessionFeedback.from_json(paths["labels"])
    assert [label for _, label in source.records] == [0, 1, 1, 0]
    raw = mne.io.read_raw_fif(out, verbose="error")
    errp_onsets = [o for o, d in zip(raw.annotations.onset, raw.annotations.description, strict=True)
                   if d.startswith("errp/v1 ")]  # fmt: skip
    assert np.allclose(errp_onsets, [s.onset for i, s in enumerate(saps) if i != 2])
    assert paths["training"] is None
