"""``errp rig train``: the Bayesian DQN learns live from the observer's decoded ErrPs.

Full access on a rig (the paper's "full access" condition): the agent of :mod:`rl` plays,
every action it takes is shown to the observer (:class:`rig.session.ObservationSession`,
one action every ``interval`` s after a fixation ``pause``), the online decoder
(:class:`rig.online.OnlineDecoder`) labels the EEG epoch of that action as soon as its
window (the model's ``tmax``, :class:`eeg.preprocessing.PreprocessingSettings`) has
arrived, and the label becomes the agent's reward (``r_env - penalty * errp``,
:class:`rl.shaping.FullAccessShaper`) before the agent takes its next step. The observer is :class:`LiveFeedback`, a :class:`rl.feedback.FeedbackSource`
handed to :func:`rl.experiment.train` as ``feedback=``; the RL package itself is unchanged.

What a session leaves (``--out FILE``, FIF by default):

- ``FILE``: the EEG with one ``sap/v1`` annotation per action (part of the rig's recorder)
  and, for FIF, one ``errp/v1`` annotation per decoded label at the same onset
  (:func:`rig.label_text.format_label`);
- ``FILE_STEM.labels.json``: the decoded labels (``errp-decoded-labels/v1``, readable by
  :class:`rl.feedback.StoredSessionFeedback`) with each label's probability, decision
  value, onset and latency;
- ``FILE_STEM.training/``: ``settings.json``, ``result.json`` and ``episodes.csv`` (the
  agent's learning curve: return, success, success rate and queries per episode);
- with ``--upload``: ``FILE`` goes to the platform through the outbox (:mod:`rig.outbox`):
  kept locally first, retried at the next rig start if the network fails, never duplicated.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from games.observed_agent import ACTION_INTERVAL_S, INITIAL_PAUSE_S
from games.sap import SAP
from rl.feedback import LABELS_FORMAT, FeedbackSource

__all__ = [
    "LiveFeedback",
    "LiveRecord",
    "LiveTrainingResult",
    "ObserverStopped",
    "add_train_parser",
    "run_live_training",
    "save_training_outputs",
]

logger = logging.getLogger(__name__)


class ObserverStopped(RuntimeError):
    """The observer ended the session (Esc / Q / closing the window)."""


@dataclass(frozen=True)
class LiveRecord:
    """One action shown live and its decoded label.

    Attributes
    ----------
    sap : SAP
    onset : float
        When its frame was shown, :func:`rig.lsl.local_clock` s.
    errp : int
        The decoded label (1 = ErrP, 0 = correct), or -1 when the epoch could not be
        decoded (e.g. NaN samples); the agent then gets no ErrP for the action.
    probability, decision : float
        The decoder's ErrP probability and decision value.
    latency : float
        Seconds from the end of the epoch window to the label.
    late : float
        Seconds the frame was shown after its scheduled time (the agent's step, decoding).
    """

    sap: SAP
    onset: float
    errp: int
    probability: float
    decision: float
    latency: float
    late: float

    @property
    def decoded(self) -> bool:
        return self.errp >= 0

    def to_dict(self) -> dict:
        if not self.decoded:
            return {"sap": self.sap.to_dict(), "onset_clock": self.onset, "late_s": self.late}
        return {
            "sap": self.sap.to_dict(), "errp": self.errp, "probability": self.probability,
            "decision": self.decision, "onset_clock": self.onset, "latency_s": self.latency,
            "late_s": self.late,
        }  # fmt: skip


class LiveFeedback(FeedbackSource):
    """The observer on the rig as a feedback source: show each SAP, return its decoded ErrP.

    Parameters
    ----------
    session : rig.session.ObservationSession
        Started; its chunks must reach ``decoder`` (:func:`run_live_training` wires it).
    decoder : rig.online.OnlineDecoder
    interval : float
        Seconds between two actions shown.
    first_onset : float
        Local-clock time of the first action (the end of the fixation pause).
    label_timeout : float
        Seconds to wait for a label after the window should have closed (no EEG arriving:
        :class:`TimeoutError`).
    name : str
        For reports (``live:S01``).
    on_record : callable or None
        ``on_record(LiveRecord)`` after each label (the progress display).
    """

    def __init__(
        self,
        session,
        decoder,
        *,
        interval: float,
        first_onset: float,
        label_timeout: float = 5.0,
        name: str = "live",
        on_record=None,
    ) -> None:
        super().__init__()
        self.session = session
        self.decoder = decoder
        self.interval = float(interval)
        self.label_timeout = float(label_timeout)
        self.name = name
        self.on_record = on_record
        self.records: list[LiveRecord] = []
        self._next = float(first_onset)

    def _label(self, saps: list[SAP]) -> np.ndarray:
        from rig.lsl import local_clock

        out = np.empty(len(saps), dtype=np.int64)
        for i, sap in enumerate(saps):
            scheduled = self._next
            if not self.session.wait_until(scheduled):
                raise ObserverStopped("the observer stopped the session")
            onset = self.session.show(sap)
            ticket = self.decoder.push_marker(sap, onset)
            deadline = onset + self.decoder.settings.tmax + self.label_timeout
            label = None
            while True:
                try:
                    label = self.decoder.wait(ticket, timeout=0.02)
                    break
                except RuntimeError as exc:  # this SAP could not be decoded: no label
                    logger.warning("action %d: %s; the agent gets no ErrP for it",
                                   len(self.records) + 1, exc)  # fmt: skip
                    break
                except TimeoutError:
                    if not self.session.wait_until(local_clock()):
                        raise ObserverStopped("the observer stopped the session") from None
                    if local_clock() > deadline:
                        raise TimeoutError(
                            f"no decoded label {self.label_timeout:g} s after the window of "
                            f"action {len(self.records) + 1} closed: is EEG arriving?"
                        ) from None
            late = max(0.0, onset - scheduled)
            if label is None:
                nan = float("nan")
                record = LiveRecord(sap, onset, -1, nan, nan, nan, late)
            else:
                record = LiveRecord(
                    sap, onset, label.errp, label.probability, label.decision, label.latency,
                    late,
                )  # fmt: skip
            self.records.append(record)
            if self.on_record is not None:
                self.on_record(record)
            self._next = max(scheduled + self.interval, onset + self.interval * 0.5)
            out[i] = max(record.errp, 0)
        return out


@dataclass
class LiveTrainingResult:
    """What :func:`run_live_training` returns."""

    result: object | None
    """The :class:`rl.experiment.Result` (None when the observer stopped early)."""
    records: list[LiveRecord] = field(default_factory=list)
    stopped: bool = False


def run_live_training(
    session,
    decoder,
    settings,
    *,
    interval: float = ACTION_INTERVAL_S,
    pause: float = INITIAL_PAUSE_S,
    progress: bool = True,
) -> LiveTrainingResult:
    """Train ``settings`` (one seed, method ``full_access``) with the live observer.

    Parameters
    ----------
    session : rig.session.ObservationSession
        Started here if it is not yet; the caller closes it.
    decoder : rig.online.OnlineDecoder
        Built for the session's channels and rate; attached here for the chunks (attach it
        before starting the session so that it sees the stream from its first sample).
    settings : rl.settings.Settings
        ``method="full_access"``, feedback kind ``live``, exactly one seed.
    interval, pause : float
        Seconds between actions, and of fixation before the first.
    progress : bool
        A progress bar (episodes, queries, ErrP rate, success rate) on stderr.

    Returns
    -------
    LiveTrainingResult
    """
    from tqdm import tqdm

    from rl.experiment import train

    if settings.method != "full_access" or len(settings.seeds) != 1:
        raise ValueError("live training is full access with a single seed")
    if interval < decoder.settings.tmax + 0.02:
        raise ValueError(
            f"--interval {interval:g} s is shorter than the decoder's window "
            f"({decoder.settings.tmax:g} s): each label must arrive before the next action"
        )
    decoder.attach(session, markers=False)  # the SAPs are pushed by LiveFeedback
    session.start()
    first = session.fixation("Relax and watch the agent learn. It starts in a moment.") + pause
    bar = tqdm(
        total=settings.max_episodes, unit="episode", desc="train", file=sys.stderr,
        disable=not progress,
    )  # fmt: skip

    def on_record(record: LiveRecord) -> None:
        n = len(feedback.records)
        errp = sum(r.errp for r in feedback.records if r.decoded)
        bar.set_postfix(actions=n, errp=f"{errp / n:.0%}", latency=f"{1000 * record.latency:.0f}ms")

    feedback = LiveFeedback(
        session, decoder, interval=interval, first_onset=first,
        name=f"live:{settings.feedback.subject}", on_record=on_record,
    )  # fmt: skip
    try:
        result = train(settings, progress=bar.update, feedback=feedback)
    except ObserverStopped:
        logger.warning("stopped by the observer after %d actions", len(feedback.records))
        return LiveTrainingResult(None, feedback.records, stopped=True)
    finally:
        bar.close()
    return LiveTrainingResult(result, feedback.records)


def save_training_outputs(out: str | Path, live: LiveTrainingResult, *, subject: str) -> dict:
    """Write the labels, the learning curve and (FIF) the label annotations beside ``out``.

    Returns
    -------
    paths : dict
        ``{"recording", "labels", "training"}`` (``training`` is None without a result).
    """
    from rig.label_text import LABEL_PREFIX

    out = Path(out)
    labels_path = out.with_name(out.name.split(".")[0] + ".labels.json")
    data = {
        "format": LABELS_FORMAT, "name": f"live:{subject}", "recording": out.name,
        "labels": [r.to_dict() for r in live.records if r.decoded],
        "undecoded": [r.to_dict() for r in live.records if not r.decoded],
    }  # fmt: skip
    tmp = labels_path.with_name(labels_path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
    os.replace(tmp, labels_path)
    training = None
    if live.result is not None:
        training = live.result.write(out.with_name(out.name.split(".")[0] + ".training"))
    if out.suffix == ".fif" and live.records:
        import mne

        from eeg.io.base import saps_from_raw
        from eeg.markers import format_marker

        raw = mne.io.read_raw_fif(out, preload=True, verbose="error")
        saps = saps_from_raw(raw)
        texts = [format_marker(r.sap) for r in live.records]
        if [format_marker(s) for s in saps] != texts:
            logger.warning("%s: SAP annotations differ from the actions labelled; labels not "
                           "annotated (they are in %s)", out, labels_path)  # fmt: skip
        else:
            pairs = list(zip(live.records, saps, texts, strict=True))
            labels = [
                f"{LABEL_PREFIX} errp={r.errp} p={r.probability:.4f} d={r.decision:.6g} "
                f"latency_ms={1000 * r.latency:.2f} {t}"
                for r, _, t in pairs
                if r.decoded
            ]
            onsets = [s.onset + raw.first_time for r, s, _ in pairs if r.decoded]
            raw.annotations.append(onsets, [0.0] * len(onsets), labels)
            tmp_fif = out.with_name(out.stem + ".tmp_raw.fif")
            raw.save(tmp_fif, overwrite=True, verbose="error")
            os.replace(tmp_fif, out)
    return {"recording": out, "labels": labels_path, "training": training}


# --------------------------------------------------------------------------- CLI
def _cell(text: str) -> tuple[int, int]:
    try:
        r, c = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ROW,COL, got {text!r}") from None
    return r, c


def add_train_parser(rig_subparsers: argparse._SubParsersAction) -> None:
    """``errp rig train`` (listed in :data:`rig.cli.RIG_SUBCOMMANDS`)."""
    from games.sap import GAMES
    from rig.cli_options import (
        add_display_arguments,
        add_marker_arguments,
        add_output_arguments,
        add_source_arguments,
        non_negative_float,
        positive_float,
        positive_int,
    )

    parser = rig_subparsers.add_parser(
        "train",
        help="train the Bayesian DQN live from the observer's decoded ErrPs (full access)",
        description=(
            "Live full-access training: the Bayesian DQN agent of the RL package plays the "
            "game; every action is shown full screen at --interval with its SAP marker "
            "stamped on every sink, the online decoder labels its EEG epoch as soon as the "
            "model's epoch window has arrived (with the --model trained offline, e.g. by the "
            "platform's decoder job), and each decoded ErrP costs the agent --penalty before "
            "its next step. The EEG is recorded continuously; at the end --out holds the "
            "recording with SAP and label annotations, beside it FILE.labels.json and the "
            "learning curve in FILE.training/. With --upload the recording goes to the "
            "platform through the local outbox (retried later if the network fails, never "
            "duplicated). Exit status: 0 done, 1 failed during the session, 2 a set-up "
            "problem found before the session started (e.g. a model trained on other "
            "channels or another sampling rate)."
        ),
        epilog=(
            "example: errp rig virtual-subject --subject S02 & errp rig train --method "
            "full-access --game maze --model decoder-S02-catch.errp.npz --board LSL "
            "--lsl-stream errp-virtual-eeg --subject S02 --out s02_train.fif"
        ),
    )
    parser.add_argument(
        "--method", required=True, choices=("full-access",),
        help="how labels become reward: full access (every action is a query)",
    )  # fmt: skip
    parser.add_argument("--game", required=True, choices=GAMES)
    parser.add_argument(
        "--model", required=True, metavar="FILE|URL",
        help="the decoder: an .errp.npz file or a platform job's file URL (downloaded with "
        "--token)",
    )  # fmt: skip
    g = parser.add_argument_group("training")
    g.add_argument(
        "--interval",
        type=positive_float,
        default=ACTION_INTERVAL_S,
        help="s between actions (default %(default)g)",
    )
    g.add_argument(
        "--pause",
        type=non_negative_float,
        default=INITIAL_PAUSE_S,
        help="s of fixation first (default %(default)g)",
    )
    g.add_argument(
        "--max-episodes", type=positive_int, default=200, help="episode cap (default 200)"
    )
    g.add_argument("--seed", type=int, default=0, help="RL seed (default 0)")
    g.add_argument("--penalty", type=float, help="reward cost of a decoded ErrP (default 0.1)")
    g.add_argument("--max-episode-steps", type=positive_int, help="step limit of an episode")
    g.add_argument("--start", type=_cell, metavar="ROW,COL", help="maze: start cell")
    g.add_argument("--target", type=_cell, metavar="ROW,COL", help="maze: target cell")
    g.add_argument(
        "--success-window", type=positive_int, help="episodes of the success rate (default 32)"
    )
    g.add_argument(
        "--label-stream", default="errp-labels", metavar="NAME",
        help="LSL outlet of the decoded labels (default %(default)s); 'none' for none",
    )  # fmt: skip
    add_source_arguments(parser)
    add_marker_arguments(parser)
    add_display_arguments(parser)
    add_output_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=train_command)


def _settings(args):
    from rl.settings import FeedbackSettings, Settings, ShapingSettings

    env_kwargs = {}
    if args.start is not None:
        env_kwargs["start"] = list(args.start)
    if args.target is not None:
        env_kwargs["target"] = list(args.target)
    shaping = (
        ShapingSettings()
        if args.penalty is None
        else ShapingSettings(full_access_penalty=args.penalty)
    )
    extra = {} if args.success_window is None else {"success_window": args.success_window}
    return Settings(
        game=args.game, method="full_access", seeds=(args.seed,),
        feedback=FeedbackSettings(kind="live", subject=args.subject), shaping=shaping,
        max_episodes=args.max_episodes, max_episode_steps=args.max_episode_steps,
        env_kwargs=env_kwargs, name=f"errp rig train {args.game} {args.subject}", **extra,
    )  # fmt: skip


def train_command(args: argparse.Namespace) -> int:
    from eeg.models import ModelError
    from rig.cli_options import session_from_args, upload_recording
    from rig.errors import RigError
    from rig.model_source import OnlineError, load_online_model
    from rig.online import OnlineDecoder
    from rig.outbox import flush_at_start

    if args.upload is not None and not args.token:
        logger.error("--upload needs --token (or ERRP_RIG_TOKEN)")
        return 2
    flush_at_start(args.token, server=args.upload, folder=args.outbox)
    try:
        settings = _settings(args)
        if args.game != "maze" and (args.start or args.target):
            raise ValueError("--start / --target are for the maze")
        import games

        games.make(args.game, **settings.env_kwargs).close()  # a bad cell fails here
        model = load_online_model(args.model, token=args.token)
    except (ValueError, OnlineError, ModelError) as error:
        logger.error("%s", error)
        return 2
    try:
        session = session_from_args(
            args, game=args.game, description=f"errp rig train {args.game} subject {args.subject}"
        )
    except RigError as error:
        logger.error("%s", error)
        return 2
    label_stream = None if args.label_stream.lower() == "none" else args.label_stream
    try:
        decoder = OnlineDecoder(
            model, session.ch_names, session.sfreq, lsl_outlet=label_stream or False
        )
    except (OnlineError, ModelError) as error:  # ModelMismatch: the model does not fit
        session.abort()
        logger.error("%s", error)
        return 2
    print(
        f"source: {session.source.description}; model: {args.model}; markers: "
        f"{', '.join(s.name for s in session.sinks) or 'none'}; labels: "
        f"{'LSL ' + label_stream if label_stream else 'no LSL outlet'}",
        file=sys.stderr,
    )
    stopped = threading.Event()
    signal.signal(signal.SIGTERM, lambda signum, frame: stopped.set())
    try:
        decoder.attach(session, markers=False)  # from the first sample on, as the recording
        session.start()
        wait = args.wait_for_consumer
        if (
            wait > 0
            and session.lsl_sink is not None
            and not session.lsl_sink.wait_for_consumers(wait)
        ):
            raise RigError(
                f"nobody reads the LSL markers {args.lsl_markers!r} after {wait:g} s "
                "(start LabRecorder or the virtual subject)"
            )
        pump = session.display.pump  # a SIGTERM stops the session between two actions
        session.display.pump = lambda: pump() and not stopped.is_set()
        try:
            live = run_live_training(
                session, decoder, settings, interval=args.interval, pause=args.pause,
                progress=not args.no_progress,
            )  # fmt: skip
        finally:
            decoder.close()
        path = session.close()
    except (RigError, TimeoutError, ValueError) as error:
        session.abort()
        logger.error("session failed: %s", error)
        return 1
    except KeyboardInterrupt:
        session.abort()
        logger.error("interrupted; the continuous recording is in %s", session.recorder.csv_path)
        return 1
    paths = save_training_outputs(path, live, subject=args.subject)
    n = len(live.records)
    decoded = [r for r in live.records if r.decoded]
    errp = sum(r.errp for r in decoded)
    latencies = [r.latency for r in decoded]
    summary = f"{n} actions shown, {errp} decoded ErrPs"
    if len(decoded) < n:
        summary += f", {n - len(decoded)} not decodable (no ErrP given)"
    if latencies:
        summary += f", label latency p50 {1000 * float(np.median(latencies)):.0f} ms"
    if live.result is not None:
        run = live.result.runs[0]
        done = f"complete at episode {run.complete_episode}" if run.completed else "not complete"
        summary += f"; {run.n_episodes} episodes, {done}"
    print(f"{summary}\nrecording: {paths['recording']}\nlabels: {paths['labels']}", file=sys.stderr)
    if paths["training"] is not None:
        print(f"learning curve: {paths['training']}", file=sys.stderr)
    if args.upload:
        return upload_recording(args, path, args.game, session.sfreq)
    return 0
