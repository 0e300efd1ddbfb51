"""Kind ``demo_lab``: seed the demo lab with simulated sessions, then queue their analyses.

Simulates the cohort's observation sessions of the three games and the 12-subject cohort's
Maze sessions, stores each through the upload service the rig API uses, and returns the
zero-shot job and the subjectivity job over them as follow-ups.

Settings: ``{"subjects": 5, "actions": 150, "seed": 0, "subjectivity_subjects": 12}``.
"""

from __future__ import annotations

from games.sap import PAPER_GAME_ORDER
from jobs.kinds.base import FollowUp, JobKind, Outcome, RunContext, Setting
from jobs.kinds.fields import int_field, reject_unknown

SUBJECTIVITY_COHORT_PREFIX = "c12-"
"""Subject codes of the 12-subject cohort's Maze sessions (``c12-S01``...): other simulated
people than the 5-subject cohort's ``S01``..., so they must not share its codes."""


def validate(settings: dict) -> dict:
    reject_unknown(settings, {"subjects", "actions", "seed", "subjectivity_subjects"})
    return {
        "subjects": int_field(settings, "subjects", 5, 1, 12),
        "actions": int_field(settings, "actions", 150, 20, 2000),
        "seed": int_field(settings, "seed", 0, 0, 2**31 - 1),
        "subjectivity_subjects": int_field(settings, "subjectivity_subjects", 12, 0, 12),
    }


def _store_simulated(subject, code: str, game: str, actions: int, seed: int, folder) -> int:
    """Simulate one session, store it through the upload service; the recording's id."""
    from pathlib import Path

    from django.core.files.uploadedfile import SimpleUploadedFile

    from eeg.simulate import simulate_session
    from recordings.services import UploadRejected, recording_upload

    raw = simulate_session(subject, game, actions, seed=seed)
    path = Path(folder) / f"{code}_{game}_raw.fif"
    raw.save(path, verbose="error", overwrite=True)
    upload = SimpleUploadedFile(path.name, path.read_bytes())
    try:
        recording = recording_upload(upload=upload, subject_code=code, game=game)
    except UploadRejected as rejection:
        if rejection.code != "duplicate":  # a rerun finds what the first run stored
            raise RuntimeError(f"{path.name}: {rejection.message}") from None
        recording = rejection.existing
    return recording.pk


def run(settings: dict, context: RunContext) -> Outcome:
    import tempfile

    from eeg.simulate import cohort, cohort12

    n = settings["subjects"]
    subjects = cohort(5)[:n] if n <= 5 else cohort12()[:n]
    pairs = [(s, s.subject_id, g) for s in subjects for g in PAPER_GAME_ORDER]
    maze12 = [
        (s, SUBJECTIVITY_COHORT_PREFIX + s.subject_id, "maze")
        for s in cohort12()[: settings["subjectivity_subjects"]]
    ]
    ids, ids12, total = [], [], len(pairs) + len(maze12)
    with tempfile.TemporaryDirectory() as folder:
        for index, (subject, code, game) in enumerate(pairs + maze12, 1):
            seed = settings["seed"] * 1000 + index
            pk = _store_simulated(subject, code, game, settings["actions"], seed, folder)
            (ids if index <= len(pairs) else ids12).append(pk)
            context.progress(
                index / total * 0.95, f"stored session {index}/{total} ({code} {game})"
            )
    # One job: the zero-shot result carries the within-game CV as well, and a single long job
    # leaves the worker's second process free for short tasks.
    follow_ups = [FollowUp("zeroshot", {"recordings": ids})]
    if len(ids12) >= 2:
        follow_ups.append(FollowUp("subjectivity", {"recordings": ids12}))
    return Outcome({"recordings": ids, "subjectivity_recordings": ids12}, follow_ups)


SETTINGS = (
    Setting("subjects", "simulated subjects of the cohort whose three games are stored (1-12)",
            default=5),
    Setting("actions", "SAPs (agent moves) per simulated session (20-2000)", default=150),
    Setting("seed", "seed of the simulations", default=0),
    Setting("subjectivity_subjects", "subjects of the 12-subject Maze cohort for the "
            "subjectivity analyses (0: none)", default=12),
)  # fmt: skip
KIND = JobKind("demo_lab", validate, run, settings=SETTINGS)
