"""The ready demo study at ``/study/demo/``, created by a data migration (so ``make run``, which
migrates first, always has it) and by tests that need it after a database flush."""

from __future__ import annotations

from studies import defaults

DEMO = {
    "slug": "demo",
    "title": "Demo: label the maze agent's moves",
    # The paper's three paces, but one short trial each, so that trying it takes two minutes.
    "intervals_s": [1.5, 1.0, 0.5],
    "trials_per_instance": 1,
    "max_moves_per_trial": 30,
    "practice_moves": 6,
}


def ensure_demo(study_model) -> bool:
    """Create the demo study unless a study with its slug exists; True when created.

    ``study_model`` is the ``Study`` class: the real one, or a migration's historical one.
    """
    if study_model.objects.filter(slug=DEMO["slug"]).exists():
        return False
    study_model.objects.create(
        **DEMO,
        consent_text=defaults.CONSENT_TEXT,
        instructions_text=defaults.INSTRUCTIONS_TEXT,
        completion_text=defaults.COMPLETION_TEXT,
        p_correct=defaults.P_CORRECT,
        lead_in_s=defaults.LEAD_IN_S,
        practice_interval_s=defaults.PRACTICE_INTERVAL_S,
        key_correct=defaults.KEY_CORRECT,
        key_wrong=defaults.KEY_WRONG,
        maze=defaults.default_maze(),
        survey_items=defaults.default_survey_items(),
        resume_window_minutes=defaults.RESUME_WINDOW_MINUTES,
    )
    return True
