"""Kinds ``decoder`` and ``zeroshot``: thin adapters over :mod:`eeg.evaluation`.

Settings of both: ``{"recordings": [ids...], "n_splits": 10, "seed": 0}``.
"""

from __future__ import annotations

from games.sap import paper_order
from jobs.kinds.base import JobKind, RunContext, Setting
from jobs.kinds.fields import int_field, recording_ids, reject_unknown
from jobs.kinds.sessions import example_recordings, load_sessions, progress_between
from jobs.results import DecoderResult, ZeroShotResult

MODEL_SUFFIX = ".errp.npz"
"""The decoder models a decoder job writes (``eeg.models`` files): what a rig may fetch."""


def validate(settings: dict) -> dict:
    reject_unknown(settings, {"recordings", "n_splits", "seed"})
    return {
        "recordings": recording_ids(settings),
        "n_splits": int_field(settings, "n_splits", 10, 2, 20),
        "seed": int_field(settings, "seed", 0, 0, 2**31 - 1),
    }


def run_decoder(settings: dict, context: RunContext) -> DecoderResult:
    """10-fold CV of the decoder per subject and game (AUC, sensitivity, specificity), the
    final models, and per game the figures the manual-vs-ErrP comparison shows."""
    from eeg.decoding import ErrPDecoder
    from eeg.evaluation import within_game
    from eeg.models import save_model
    from jobs.decoded import decode_time_ms, errp_figure, session_source

    progress = context.progress
    sessions, loaded = load_sessions(settings["recordings"], progress, 0.2)
    within = within_game(
        sessions, n_splits=settings["n_splits"], seed=settings["seed"],
        on_step=progress_between(progress, 0.2, 0.9, "cross-validation: fold"),
    )  # fmt: skip
    models = []
    decode_ms: dict[str, list[float]] = {}
    final = [(subject, game) for subject, games in sessions.items() for game in games]
    for index, (subject, game) in enumerate(final, 1):
        epochs = sessions[subject][game]
        known = epochs.y >= 0
        model = ErrPDecoder().fit(epochs.X[known], epochs.y[known])
        decode_ms.setdefault(game, []).append(decode_time_ms(model, epochs.X[known]))
        if context.artifact_dir is not None:
            name = f"decoder-{subject}-{game}{MODEL_SUFFIX}"
            save_model(
                context.artifact_dir / name, model, ch_names=epochs.ch_names, sfreq=epochs.sfreq,
                provenance={"subject": subject, "game": game, "epochs": int(known.sum()), "job": context.job_id},
            )  # fmt: skip
            models.append(name)
        progress(
            0.9 + 0.08 * index / len(final), f"final models {index}/{len(final)} ({subject} {game})"
        )
    figures = []
    for game in sorted(decode_ms, key=paper_order):
        subjects = [s for s in within["per_subject"] if game in within["per_subject"][s]]
        rates = [
            (
                within["per_subject"][s][game]["specificity"],
                within["per_subject"][s][game]["sensitivity"],
            )
            for s in subjects
        ]
        source = session_source([e for e in loaded if e["game"] == game])
        epochs = next(sessions[s][game] for s in subjects)
        figures.append(
            errp_figure(
                game=game,
                label=f"decoder job, {settings['n_splits']}-fold CV, {len(subjects)} subjects ({source})",
                source=source,
                per_subject_rates=rates,
                epoch_end_s=float(epochs.times[-1]),
                decode_ms=decode_ms[game],
            )
        )
    return {"recordings": loaded, "within_game": within, "models": models, "errp_figures": figures}


def run_zeroshot(settings: dict, context: RunContext) -> ZeroShotResult:
    """The zero-shot matrix (train on one game, test on another), with the within-game CV on
    its diagonal, and the grand-average error-minus-correct waveforms per game."""
    from eeg.evaluation import grand_average, within_game, zero_shot

    progress = context.progress
    sessions, loaded = load_sessions(settings["recordings"], progress, 0.15)
    within = within_game(
        sessions, n_splits=settings["n_splits"], seed=settings["seed"],
        on_step=progress_between(progress, 0.15, 0.7, "cross-validation: fold"),
    )  # fmt: skip
    matrix = zero_shot(
        sessions, n_splits=settings["n_splits"], seed=settings["seed"], within=within,
        on_step=progress_between(progress, 0.7, 0.95, "zero-shot: model"),
    )  # fmt: skip
    progress(0.95, "grand averages")
    return {
        "recordings": loaded,
        "within_game": within,
        "zero_shot": matrix,
        "grand_average": grand_average(sessions),
    }


SETTINGS = (
    Setting(
        "recordings", "ids of stored sessions (required; the sessions page ticks them): "
        "a model per subject and game", example=lambda: example_recordings(kind="one_subject"),
    ),
    Setting("n_splits", "folds of the cross-validation (2-20)", default=10),
    Setting("seed", "seed of the fold split", default=0),
)  # fmt: skip
DECODER = JobKind(
    "decoder", validate, run_decoder, on_sessions=True, rig_files=(MODEL_SUFFIX,),
    settings=SETTINGS,
)  # fmt: skip
ZEROSHOT = JobKind("zeroshot", validate, run_zeroshot, on_sessions=True, settings=SETTINGS)
