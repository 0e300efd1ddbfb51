"""Defaults of a new study, from the paper's manual-labelling experiment.

"We designed a maze game and generated 3 instances of it where each instance got progressively
faster ... a time delay of 1.5 seconds between successive actions ... 1.0 and 0.5 seconds ...
3 trials in each instance ... the AI agent made the correct move with a probability of 0.8."
After each instance the participants answered a survey: comfort on a 1-7 scale, whether they
were able to mark all actions correctly, the ideal interval for labelling, and whether a
shorter / longer interval would change their accuracy and mental burden.

The maze comes from :mod:`games` (the one source of the layout, start, target and colours that
the Gymnasium env, the renderer and this study share); nothing here redefines it.
"""

from __future__ import annotations

import copy

INTERVALS_S: tuple[float, ...] = (1.5, 1.0, 0.5)
TRIALS_PER_INSTANCE = 3
P_CORRECT = 0.8
MAX_MOVES_PER_TRIAL = 100
"""A trial ends when the agent reaches the target or after this many moves (the shortest path
is 30 moves; an agent right 80 % of the time needs about 45, so 100 lets nearly every trial
end at the target while bounding a trial to 150 s at the slowest pace)."""
LEAD_IN_S = 3.0
"""Countdown before the first move of a trial."""
PRACTICE_MOVES = 8
PRACTICE_INTERVAL_S = 1.5
KEY_CORRECT = "j"
KEY_WRONG = "f"
RESUME_WINDOW_MINUTES = 60

CONSENT_TEXT = """\
You are invited to take part in a research study on how people judge the actions of an
artificial agent. You will watch an agent walk through a small maze and press a key for every
move it makes: one key when the move brings it closer to the goal, another when it does not.
After each part you answer a few questions about how it felt.

Taking part is voluntary: you may stop at any time.
We record your key presses, their timing, your answers to the questions, and technical
details of your browser and screen (browser name, operating system, refresh rate). We do not
record your name, e-mail or any other personal data; a crowd-platform worker id is replaced by
a one-way code before anything is stored.
"""

INSTRUCTIONS_TEXT = """\
An agent (the blue disc) walks from the top-left of the maze to the green cross. Every move
it makes is either correct (one step along a shortest way to the cross) or wrong (a step away
from it, or a bump into a wall, shown as a quick orange blink).

Press the CORRECT key as soon as you see a correct move, and the WRONG key as soon as you see
a wrong move. Try to label every move, as quickly and as accurately as you can.
"""

COMPLETION_TEXT = "Your answers have been saved. You may close this page."

LIKERT_EFFECT_LABELS = ("decrease a lot", "decrease", "no change", "increase", "increase a lot")

SURVEY_ITEMS: list[dict] = [
    {
        "key": "comfort",
        "type": "likert",
        "text": "How comfortable were you labelling the agent's moves at this speed?",
        "min": 1,
        "max": 7,
        "labels": ["very uncomfortable", "very comfortable"],
    },
    {
        "key": "able_all",
        "type": "yesno",
        "text": "Were you able to mark all actions correctly?",
    },
    {
        "key": "ideal_interval",
        "type": "choice",
        "text": "What time between two moves would let you label every move comfortably?",
        "options": ["under 0.5 s", "0.5-1.0 s", "1.0-1.5 s", "1.5-3.0 s", "over 3.0 s"],
    },
    {
        "key": "shorter_accuracy",
        "type": "likert",
        "text": "If the time between moves were shorter, your labelling accuracy would ...",
        "min": 1,
        "max": 5,
        "labels": list(LIKERT_EFFECT_LABELS),
    },
    {
        "key": "shorter_burden",
        "type": "likert",
        "text": "If the time between moves were shorter, your mental burden would ...",
        "min": 1,
        "max": 5,
        "labels": list(LIKERT_EFFECT_LABELS),
    },
    {
        "key": "longer_accuracy",
        "type": "likert",
        "text": "If the time between moves were longer, your labelling accuracy would ...",
        "min": 1,
        "max": 5,
        "labels": list(LIKERT_EFFECT_LABELS),
    },
    {
        "key": "longer_burden",
        "type": "likert",
        "text": "If the time between moves were longer, your mental burden would ...",
        "min": 1,
        "max": 5,
        "labels": list(LIKERT_EFFECT_LABELS),
    },
]
"""The paper's post-instance questionnaire (it used Qualtrics; here it is part of the study)."""


def default_survey_items() -> list[dict]:
    """A fresh copy of :data:`SURVEY_ITEMS` (a JSONField default must be a callable)."""
    return copy.deepcopy(SURVEY_ITEMS)


def default_intervals() -> list[float]:
    return list(INTERVALS_S)


def default_maze() -> dict:
    """The maze of the paper's experiments, as the study stores it: layout, start, target."""
    from studies.move_plans import maze_spec

    spec = maze_spec()
    return {
        "layout": list(spec["layout"]),
        "start": list(spec["start"]),
        "target": list(spec["target"]),
    }
