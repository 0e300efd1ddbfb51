"""Kinds ``decoder`` and ``zeroshot``: thin adapters over :mod:`eeg.evaluation`.

Settings of both: ``{"recordings": [ids...], "n_splits": 10, "seed": 0}`` and the decoder's
settings, the paper's by default (:data:`DECODER_DEFAULTS`): ``band`` ``[lo, hi]`` Hz,
``window`` ``[t0, t1]`` s, ``baseline`` ``[t0, t1]`` s or null, ``channels`` (names, or
null: every EEG channel), ``classifier`` ``"paper"`` (Algorithm 1's elastic net) or
``"lr"`` (logistic regression on the tangent space), ``nfilter`` (xDAWN filters per class),
``nelec`` (electrodes kept), ``ts_metric``, and the regularisation: ``alpha_grid`` /
``alpha`` (paper) or ``C_grid`` / ``C`` (lr); an empty grid fixes the strength. Recordings
are grouped per subject and task (a game, or a dataset's own task); a job whose recordings
overlap (one session stored twice, :func:`recordings.selectors.overlapping_recordings`) is
refused.
"""

from __future__ import annotations

import re

from jobs.kinds.base import JobKind, RunContext, Setting, SettingsError
from jobs.kinds.fields import (
    choice_field,
    float_field,
    int_field,
    number_list_field,
    pair_field,
    recording_ids,
    reject_unknown,
)
from jobs.kinds.sessions import example_recordings, load_sessions, progress_between
from jobs.results import DecoderResult, ZeroShotResult, compared_settings

MODEL_SUFFIX = ".errp.npz"
"""The decoder models a decoder job writes (``eeg.models`` files): what a rig may fetch."""


DECODER_DEFAULTS: dict = {
    "band": [0.5, 40.0],
    "window": [0.0, 0.8],
    "baseline": [-0.2, 0.0],
    "channels": None,
    "classifier": "paper",
    "nfilter": 4,
    "nelec": 8,
    "ts_metric": "logeuclid",
    "alpha_grid": [1e-4, 1e-3, 1e-2],
    "alpha": 1e-4,
    "C_grid": [0.1, 1.0, 10.0],
    "C": 1.0,
}
"""The paper's decoder (Algorithm 1) and preprocessing: what a job leaves out.
The same values as :class:`eeg.decoding.DecoderSettings` and
:class:`eeg.preprocessing.PreprocessingSettings` (a test holds them equal)."""
MAX_CHANNELS = 256
MAX_GRID = 10
STRENGTHS = (1e-8, 1e6)
"""Regularisation strengths a job may ask for (alpha, C and their grids)."""
_CHANNEL_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.\-]{0,31}$")


def decoder_settings(settings: dict) -> dict:
    """The decoder options of ``settings`` (defaults :data:`DECODER_DEFAULTS`), checked
    field by field and then by the EEG package's own settings classes, so what a job
    stores is what ``errp decode`` would accept."""
    from eeg.decoding import DecoderSettings
    from eeg.preprocessing import PreprocessingError

    d = DECODER_DEFAULTS
    classifier = choice_field(settings, "classifier", d["classifier"], ("paper", "lr"))
    other = ("C", "C_grid") if classifier == "paper" else ("alpha", "alpha_grid")
    for name in other:
        if name in settings and settings[name] != DECODER_DEFAULTS[name]:
            raise SettingsError(
                f"settings.{name} applies to the other classifier, not {classifier!r}",
            )
    channels = settings.get("channels")
    if channels is not None:
        if (
            not isinstance(channels, list)
            or not 1 <= len(channels) <= MAX_CHANNELS
            or not all(isinstance(c, str) and _CHANNEL_NAME.match(c) for c in channels)
        ):
            raise SettingsError(
                f"settings.channels must be null (every EEG channel) or a list of 1-"
                f"{MAX_CHANNELS} channel names, got {channels!r:.60}",
                field="settings.channels",
            )
        twice = sorted({c for c in channels if channels.count(c) > 1})
        if twice:
            raise SettingsError(
                f"settings.channels: {', '.join(twice)} given twice", field="settings.channels"
            )
    options = {
        "band": pair_field(settings, "band", d["band"], 0.01, 500.0),
        "window": pair_field(settings, "window", d["window"], -2.0, 5.0),
        "baseline": pair_field(settings, "baseline", d["baseline"], -2.0, 5.0, nullable=True),
        "channels": list(channels) if channels is not None else None,
        "classifier": classifier,
        "nfilter": int_field(settings, "nfilter", d["nfilter"], 1, 16),
        "nelec": int_field(settings, "nelec", d["nelec"], 1, 64),
        "ts_metric": choice_field(settings, "ts_metric", d["ts_metric"], ("logeuclid", "riemann")),
        "alpha_grid": number_list_field(
            settings, "alpha_grid", d["alpha_grid"], *STRENGTHS, longest=MAX_GRID
        ),
        "alpha": float_field(settings, "alpha", d["alpha"], *STRENGTHS),
        "C_grid": number_list_field(settings, "C_grid", d["C_grid"], *STRENGTHS, longest=MAX_GRID),
        "C": float_field(settings, "C", d["C"], *STRENGTHS),
    }
    try:
        preprocessing_of(options)
    except PreprocessingError as error:
        field = "baseline" if "baseline" in str(error) else "window"
        raise SettingsError(f"settings.{field}: {error}") from None
    try:
        DecoderSettings(**_decoder_kwargs(options))
    except (TypeError, ValueError) as error:
        raise SettingsError(f"settings.classifier: {error}") from None
    return options


def _decoder_kwargs(options: dict) -> dict:
    keys = ("classifier", "nfilter", "nelec", "ts_metric", "alpha_grid", "alpha", "C_grid", "C")
    kw = {k: options.get(k, DECODER_DEFAULTS[k]) for k in keys}
    kw["alpha_grid"], kw["C_grid"] = tuple(kw["alpha_grid"]), tuple(kw["C_grid"])
    return kw


def preprocessing_of(options: dict):
    """The :class:`eeg.preprocessing.PreprocessingSettings` of a job's (stored) settings; a
    job stored before the options existed gets the paper's."""
    from eeg.preprocessing import PreprocessingSettings

    band = options.get("band", DECODER_DEFAULTS["band"])
    window = options.get("window", DECODER_DEFAULTS["window"])
    baseline = options.get("baseline", DECODER_DEFAULTS["baseline"])
    return PreprocessingSettings(
        l_freq=band[0], h_freq=band[1], tmin=window[0], tmax=window[1],
        baseline=tuple(baseline) if baseline is not None else None,
    )  # fmt: skip


def decoder_of(options: dict):
    """A new unfitted :class:`eeg.decoding.ErrPDecoder` of a job's (stored) settings."""
    from eeg.decoding import DecoderSettings

    return DecoderSettings(**_decoder_kwargs(options)).make()


def _check_recordings(ids: list[int], options: dict) -> None:
    """Refuse recordings one job cannot decode together: two copies of one session (their
    epochs would fall in training and test folds), a band edge at or above a recording's
    Nyquist frequency, a kept channel a recording lacks."""
    from recordings.selectors import overlapping_recordings, recording_signal_facts
    from recordings.services import recordings_fingerprint_missing

    recordings_fingerprint_missing(ids)  # those stored before uploads computed them
    overlaps = overlapping_recordings(ids)
    if overlaps:
        first, copy = overlaps[0]
        raise SettingsError(
            f"settings.recordings: recording {copy.pk} ({copy.original_name}) is a copy of "
            f"recording {first.pk} ({first.original_name}), the same session (same signals "
            "and events): its epochs would be counted twice; keep one of them",
            field="settings.recordings",
        )
    high = options["band"][1]
    for row in recording_signal_facts(ids):
        if high >= row.sfreq / 2:
            raise SettingsError(
                f"settings.band: the high edge {high:g} Hz is not below the Nyquist frequency "
                f"of recording {row.pk} ({row.sfreq / 2:g} Hz at {row.sfreq:g} Hz)",
                field="settings.band",
            )
        if options["channels"]:
            missing = [c for c in options["channels"] if c not in row.channel_names]
            if missing:
                raise SettingsError(
                    f"settings.channels: recording {row.pk} ({row.original_name}) has no "
                    f"channel {', '.join(missing[:5])}",
                    field="settings.channels",
                )


def validate(settings: dict) -> dict:
    reject_unknown(settings, {"recordings", "n_splits", "seed", *DECODER_DEFAULTS})
    ids = recording_ids(settings)
    options = decoder_settings(settings)
    _check_recordings(ids, options)
    return {
        "recordings": ids,
        "n_splits": int_field(settings, "n_splits", 10, 2, 20),
        "seed": int_field(settings, "seed", 0, 0, 2**31 - 1),
        **options,
    }


def run_decoder(settings: dict, context: RunContext) -> DecoderResult:
    """:func:`eeg.evaluation.evaluate_decoders` on the stored sessions (10-fold CV per
    subject and game, the figures' data, the final models, per game the manual-vs-ErrP
    row); the final models are saved as job files."""
    from eeg.evaluation import evaluate_decoders
    from eeg.models import save_model

    progress = context.progress
    sessions, loaded = load_sessions(
        settings["recordings"], progress, 0.2, preprocessing=preprocessing_of(settings),
        channels=settings.get("channels"),
    )  # fmt: skip
    evaluation = evaluate_decoders(
        sessions, n_splits=settings["n_splits"], seed=settings["seed"],
        decoder=decoder_of(settings), recordings=loaded, evaluation="decoder job",
        settings=compared_settings(settings),
        on_step=progress_between(progress, 0.2, 0.9, "cross-validation: fold"),
        on_model=progress_between(progress, 0.9, 0.98, "final models"),
    )  # fmt: skip
    models = []  # the job's files: one model per subject and game
    if context.artifact_dir is not None:
        for fitted in evaluation["models"]:
            subject, game = fitted["subject"], fitted["game"]
            name = f"decoder-{subject}-{game}{MODEL_SUFFIX}"
            save_model(
                context.artifact_dir / name, fitted["model"], ch_names=fitted["ch_names"],
                sfreq=fitted["sfreq"], preprocessing=preprocessing_of(settings).to_dict(),
                provenance={"subject": subject, "game": game, "epochs": fitted["n_epochs"], "job": context.job_id},
            )  # fmt: skip
            models.append(name)
    return {
        "recordings": loaded, "within_game": evaluation["within_game"], "models": models,
        "errp_figures": evaluation["errp_figures"], "figures": evaluation["figures"],
        "settings": settings,
    }  # fmt: skip


def run_zeroshot(settings: dict, context: RunContext) -> ZeroShotResult:
    """:func:`eeg.evaluation.evaluate_zero_shot` on the stored sessions: the zero-shot matrix
    (train on one game, test on another) with the within-game CV on its diagonal, and the
    grand-average error-minus-correct waveforms per game."""
    from eeg.evaluation import evaluate_zero_shot

    progress = context.progress
    sessions, loaded = load_sessions(
        settings["recordings"], progress, 0.15, preprocessing=preprocessing_of(settings),
        channels=settings.get("channels"),
    )  # fmt: skip
    _check_shared_channels(sessions)
    evaluation = evaluate_zero_shot(
        sessions, n_splits=settings["n_splits"], seed=settings["seed"],
        decoder=decoder_of(settings),
        on_step=progress_between(progress, 0.15, 0.7, "cross-validation: fold"),
        on_model=progress_between(progress, 0.7, 0.95, "zero-shot: model"),
        on_averages=lambda: progress(0.95, "grand averages"),
    )  # fmt: skip
    return {
        "recordings": loaded,
        "within_game": evaluation["within_game"],
        "zero_shot": evaluation["zero_shot"],
        "grand_average": evaluation["grand_average"],
        "figures": evaluation["figures"],
        "settings": settings,
    }


def _check_shared_channels(sessions: dict) -> None:
    """Zero-shot transfer between a subject's tasks needs the same channels and rate."""
    for subject, tasks in sessions.items():
        names = list(tasks)
        for task in names[1:]:
            a, b = tasks[names[0]], tasks[task]
            if a.ch_names != b.ch_names or a.sfreq != b.sfreq or a.X.shape[2] != b.X.shape[2]:
                raise SettingsError(
                    f"{subject}: tasks {names[0]} and {task} differ in channels or sampling "
                    "rate; zero-shot transfer between them needs the same (keep common "
                    "channels with settings.channels)",
                    field="settings.channels",
                )


SETTINGS = (
    Setting(
        "recordings", "ids of stored sessions (required; the sessions page ticks them): "
        "a model per subject and game", example=lambda: example_recordings(kind="one_subject"),
    ),
    Setting("n_splits", "folds of the cross-validation (2-20)", default=10),
    Setting("seed", "seed of the fold split", default=0),
    Setting("band", "band-pass edges [lo, hi], Hz (the paper's 0.5-40; hi below every "
            "recording's Nyquist frequency)", default=DECODER_DEFAULTS["band"]),
    Setting("window", "epoch window [t0, t1], s relative to each action or event (paper: "
            "0-0.8)", default=DECODER_DEFAULTS["window"]),
    Setting("baseline", "baseline interval [t0, t1] (s) whose mean is subtracted, or null "
            "for none (paper: the 0.2 s before)", default=DECODER_DEFAULTS["baseline"]),
    Setting("channels", "channel names to keep, or null for every EEG channel",
            default=None),
    Setting("classifier", "paper: Algorithm 1's elastic net and threshold; lr: logistic "
            "regression on the tangent-space features", default="paper"),
    Setting("nfilter", "xDAWN filters per class (1-16)", default=DECODER_DEFAULTS["nfilter"]),
    Setting("nelec", "virtual electrodes kept by the electrode selection (1-64; none when "
            "at least 4 x nfilter)", default=DECODER_DEFAULTS["nelec"]),
    Setting("ts_metric", "metric of the tangent space: logeuclid (paper) or riemann",
            default="logeuclid"),
    Setting("alpha_grid", "paper: elastic-net strengths chosen among by an inner CV (empty: "
            "alpha fixed)", default=DECODER_DEFAULTS["alpha_grid"]),
    Setting("alpha", "paper: the fixed elastic-net strength", default=DECODER_DEFAULTS["alpha"]),
    Setting("C_grid", "lr: inverse regularisation strengths chosen among by an inner CV "
            "(empty: C fixed)", default=DECODER_DEFAULTS["C_grid"]),
    Setting("C", "lr: the fixed inverse regularisation strength", default=DECODER_DEFAULTS["C"]),
)  # fmt: skip
DECODER = JobKind(
    "decoder", validate, run_decoder, on_sessions=True, rig_files=(MODEL_SUFFIX,),
    settings=SETTINGS,
)  # fmt: skip
ZEROSHOT = JobKind("zeroshot", validate, run_zeroshot, on_sessions=True, settings=SETTINGS)
