"""Reads of the studies app: what the participant pages, the API and the staff pages show."""

from __future__ import annotations

import math
import threading
from collections import OrderedDict, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import timedelta
from urllib.parse import quote

from django.conf import settings
from django.db import connection
from django.db.models import Count, Q
from django.utils import timezone

from studies.keys import resume_code, token_hash
from studies.models import (
    BatchReceipt,
    ConsentRefusal,
    MoveEvent,
    Participant,
    Study,
    StudySession,
    SurveyResponse,
    TimingReport,
    pilot_q,
)
from studies.move_plans import maze_spec
from studies.numbers import seconds_text

ACTIVE_WITHIN = timedelta(minutes=2)
"""A session whose browser was in touch this recently counts as "active now"."""


def study_get(*, slug: str, active_only: bool = True) -> Study | None:
    queryset = Study.objects.filter(slug=slug)
    if active_only:
        queryset = queryset.filter(is_active=True)
    return queryset.first()


SURVEY_S_PER_ITEM = 8.0
"""Seconds a participant takes for one survey item, for the duration a consent page quotes."""
INSTRUCTIONS_S = 60.0
"""Reading the instructions, for the same estimate."""
_durations: dict[tuple, dict] = {}


def study_duration(study: Study) -> dict:
    """How long the study takes, from a plan drawn as a session's is (seed 0): its moves at
    their paces, each trial's lead-in, the practice, the instructions and the surveys.

    Returns
    -------
    dict
        ``minutes`` (rounded up, at least 1), ``parts``, ``moves_per_part`` (the mean,
        rounded) and ``paces`` (``"1 s or 0.5 s"``). Cached per study configuration.
    """
    from studies.move_plans import session_plan

    key = (
        study.pk, tuple(study.intervals_s), study.trials_per_instance, study.max_moves_per_trial,
        study.practice_moves, study.p_correct, study.lead_in_s, study.practice_interval_s,
        len(study.survey_items), _json_key(study.maze),
    )  # fmt: skip
    if key in _durations:
        return _durations[key]
    plan = session_plan(
        maze=study.maze, intervals_s=study.intervals_s, order=range(len(study.intervals_s)),
        trials_per_instance=study.trials_per_instance, p_correct=study.p_correct,
        max_moves=study.max_moves_per_trial, practice_moves=study.practice_moves, seed=0,
    )  # fmt: skip
    seconds = INSTRUCTIONS_S + len(plan["practice"]) * study.practice_interval_s
    moves = []
    for instance in plan["instances"]:
        n_moves = sum(len(trial) for trial in instance["trials"])
        moves.append(n_moves)
        seconds += n_moves * instance["interval_s"] + len(instance["trials"]) * study.lead_in_s
        seconds += SURVEY_S_PER_ITEM * len(study.survey_items)
    paces = sorted({float(i) for i in study.intervals_s}, reverse=True)
    result = {
        "minutes": max(1, math.ceil(seconds / 60.0)),
        "parts": len(plan["instances"]),
        "moves_per_part": round(sum(moves) / max(1, len(moves))),
        "paces": " or ".join(f"{seconds_text(p)} s" for p in paces),
    }
    if len(_durations) >= 256:  # configurations edited over a long uptime: keep it bounded
        _durations.pop(next(iter(_durations)))
    _durations[key] = result
    return result


def _json_key(value) -> str:
    import json

    return json.dumps(value, sort_keys=True)


def session_for_token(*, study: Study, token: str) -> StudySession | None:
    """The session a bearer token opens, in this study only (None for any other token)."""
    if not token or len(token) > 200:
        return None
    return (
        StudySession.objects.select_related("study", "participant")
        .filter(study=study, token_hash=token_hash(token))
        .first()
    )


def session_for_token_in(*, slug: str, token: str, with_plan: bool = True) -> StudySession | None:
    """:func:`session_for_token` by the study's slug, in one query (the API's hot path).

    ``with_plan=False`` is the records path's lookup: one plain statement, and instances
    built with :meth:`~django.db.models.Model.from_db` holding only the session's id,
    ``public_id``, status and study, and the study's id, slug and practice pace. Every other
    field is deferred, as ``.only()`` would leave it: read on first use by a query of its own
    (a survey's items, the plan through :func:`plan_index`), never a wrong default. Compiling
    the ORM's three-table ``select_related`` cost more than the rest of a batch (profile in
    ``benchmarks/bench_records_path.py``).
    """
    if not token or len(token) > 200:
        return None
    if not with_plan:
        return _session_light(slug=slug, token_hash_=token_hash(token))
    sessions = StudySession.objects.select_related("study", "participant")
    return sessions.filter(study__slug=slug, token_hash=token_hash(token)).first()


def _session_light(*, slug: str, token_hash_: str) -> StudySession | None:
    session_table, study_table = StudySession._meta.db_table, Study._meta.db_table
    with connection.cursor() as cursor:
        cursor.execute(
            f'SELECT s."id", s."public_id", s."status", s."study_id", st."practice_interval_s" '
            f'FROM "{session_table}" s INNER JOIN "{study_table}" st ON st."id" = s."study_id" '
            'WHERE st."slug" = %s AND s."token_hash" = %s',
            [slug, token_hash_],
        )
        row = cursor.fetchone()
    if row is None:
        return None
    session_id, public_id, status, study_id, practice_interval_s = row
    public_id = StudySession._meta.get_field("public_id").to_python(public_id)
    session = _partial(
        StudySession,
        {"id": session_id, "public_id": public_id, "status": status, "study_id": study_id},
    )
    study = _partial(
        Study, {"id": study_id, "slug": slug, "practice_interval_s": practice_interval_s}
    )
    StudySession.study.field.set_cached_value(session, study)
    return session


def _partial(model, values: dict):
    """A ``model`` instance holding ``values`` (by attribute name), every other field deferred,
    as a queryset's ``.only()`` builds it (``from_db`` takes the values in field order)."""
    names = [f.attname for f in model._meta.concrete_fields if f.attname in values]
    return model.from_db(connection.alias, names, [values[name] for name in names])


Move = tuple[int, str]
"""A planned move as the records path needs it: ``(action, outcome)``."""


@dataclass(frozen=True)
class PlanIndex:
    """A session's plan as the records path reads it: per move only its action and outcome,
    as tuples (a tenth of the decoded plan's memory), with the intervals.

    Attributes
    ----------
    practice : tuple of Move
    practice_interval_s : float
    instances : tuple of (interval_s, tuple of trials, each a tuple of Move)
    """

    practice: tuple[Move, ...]
    practice_interval_s: float
    instances: tuple[tuple[float, tuple[tuple[Move, ...], ...]], ...]

    @classmethod
    def of(cls, plan: dict, practice_interval_s: float) -> PlanIndex:
        def moves(items: list[dict]) -> tuple[Move, ...]:
            return tuple((int(m["action"]), str(m["outcome"])) for m in items)

        return cls(
            practice=moves(plan["practice"]),
            practice_interval_s=float(practice_interval_s),
            instances=tuple(
                (float(i["interval_s"]), tuple(moves(t) for t in i["trials"]))
                for i in plan["instances"]
            ),
        )

    @property
    def trials(self) -> int:
        return sum(len(trials) for _, trials in self.instances)

    @property
    def main_moves(self) -> int:
        """Moves of the main phase, as ``StudySession.planned_moves`` counts them."""
        return sum(len(trial) for _, trials in self.instances for trial in trials)


PLAN_CACHE_SIZE = 4096
"""Sessions whose plan index a process keeps (about 20 kB each for 240 moves)."""
_plans: OrderedDict = OrderedDict()
_plans_lock = threading.Lock()


def plan_index(session: StudySession) -> PlanIndex:
    """The :class:`PlanIndex` of ``session``, from this process's cache when it holds it.

    A plan never changes once the session is created, so the cache (by the session's random
    ``public_id``, least recently used out first) is never stale.
    """
    key = session.public_id
    with _plans_lock:
        index = _plans.get(key)
        if index is not None:
            _plans.move_to_end(key)
            return index
    if "plan" in session.get_deferred_fields():
        plan = StudySession.objects.filter(pk=session.pk).values_list("plan", flat=True).get()
    else:
        plan = session.plan
    index = PlanIndex.of(plan, session.study.practice_interval_s)
    with _plans_lock:
        _plans[key] = index
        while len(_plans) > PLAN_CACHE_SIZE:
            _plans.popitem(last=False)
    return index


def session_of_participant(*, study: Study, key: str) -> StudySession | None:
    return (
        StudySession.objects.select_related("study")
        .filter(study=study, participant__key=key)
        .first()
    )


def _public_plan(plan: dict) -> dict:
    """The plan without the oracle's outcomes: only what the browser must draw."""

    def strip(moves: list[dict]) -> list[dict]:
        return [{"from": m["from"], "to": m["to"]} for m in moves]

    return {
        "practice": strip(plan["practice"]),
        "instances": [
            {"interval_s": inst["interval_s"], "trials": [strip(t) for t in inst["trials"]]}
            for inst in plan["instances"]
        ],
    }


def session_progress(session: StudySession) -> dict:
    """What the server holds: move indices per trial, surveys, and the next sequence numbers."""
    held: dict[str, list[int]] = defaultdict(list)
    # Three plain statements, not six ORM queries: a burst of page loads (a study going
    # live) runs this once per participant.
    with connection.cursor() as cursor:
        cursor.execute(
            f'SELECT "phase", "instance", "trial", "move" FROM "{MoveEvent._meta.db_table}" '
            'WHERE "session_id" = %s ORDER BY "phase", "instance", "trial", "move"',
            [session.pk],
        )
        for phase, instance, trial, move in cursor.fetchall():
            held[f"{phase}:{instance}:{trial}"].append(move)
        cursor.execute(
            f'SELECT "instance" FROM "{SurveyResponse._meta.db_table}" WHERE "session_id" = %s '
            'ORDER BY "instance"',
            [session.pk],
        )
        surveys = [instance for (instance,) in cursor.fetchall()]
        maxima = [(MoveEvent, "seq"), (SurveyResponse, "seq"), (TimingReport, "seq"),
                  (BatchReceipt, "batch")]  # fmt: skip
        cursor.execute(
            "SELECT "
            + ", ".join(
                f'(SELECT MAX("{column}") FROM "{model._meta.db_table}" WHERE "session_id" = %s)'
                for model, column in maxima
            ),
            [session.pk] * len(maxima),
        )
        *seqs, max_batch = (value or 0 for value in cursor.fetchone())
    max_seq = max(seqs)
    return {
        "held": dict(held),
        "surveys": surveys,
        "next_seq": max_seq + 1,
        "next_batch": max_batch + 1,
        "moves_held": sum(len(v) for k, v in held.items() if k.startswith("main:")),
        "moves_planned": session.planned_moves(),
    }


def session_state(session: StudySession) -> dict:
    """Everything the study page needs to run (or resume) a session."""
    study = session.study
    spec = maze_spec()
    return {
        "session": str(session.public_id),
        "resume_code": resume_code(session.public_id),
        "status": session.status,
        "study": {
            "slug": study.slug,
            "title": study.title,
            "instructions_text": study.instructions_text,
            "completion_text": study.completion_text,
            "keys": {"correct": study.key_correct, "wrong": study.key_wrong},
            "lead_in_s": study.lead_in_s,
            "practice_interval_s": study.practice_interval_s,
            "trials_per_instance": study.trials_per_instance,
            "survey_items": study.survey_items,
        },
        "maze": {
            "layout": study.maze["layout"],
            "start": study.maze["start"],
            "target": study.maze["target"],
            "colours": spec["colours"],
            "blink_ms": 150,
        },
        "plan": _public_plan(session.plan),
        "progress": session_progress(session),
        "completion": completion_target(session) if session.status == "completed" else None,
    }


def completion_target(session: StudySession) -> dict:
    """Where a completed participant goes: Prolific, an MTurk submit, a URL, or nowhere.

    Returns
    -------
    dict
        ``{"kind": "prolific", "url", "code"}``, ``{"kind": "mturk", "submit_url"}`` (the
        browser adds the assignment id it was given, which the server never stores),
        ``{"kind": "url", "url"}`` or ``{"kind": "none"}``.
    """
    study = session.study
    source = session.participant.source
    if source == Participant.Source.PROLIFIC and study.prolific_completion_code:
        code = study.prolific_completion_code
        return {
            "kind": "prolific",
            "code": code,
            "url": settings.STUDIES_PROLIFIC_COMPLETE_URL.format(code=quote(code)),
        }
    if source == Participant.Source.MTURK and session.crowd.get("turk_submit_to"):
        return {
            "kind": "mturk",
            "submit_url": session.crowd["turk_submit_to"].rstrip("/") + "/mturk/externalSubmit",
        }
    if study.completion_url:
        return {"kind": "url", "url": study.completion_url}
    return {"kind": "none"}


# ------------------------------------------------------------------ staff
def studies_overview() -> list[dict]:
    """One row per study: real sessions, completed ones, and pilot sessions apart."""
    rows = []
    for study in Study.objects.annotate(
        n_sessions=Count("sessions", filter=pilot_q("sessions__")),
        n_completed=Count(
            "sessions",
            filter=Q(sessions__status=StudySession.Status.COMPLETED) & pilot_q("sessions__"),
        ),
        n_pilot=Count("sessions", filter=pilot_q("sessions__", pilot=True)),
    ).order_by("slug"):
        rows.append(
            {
                "study": study,
                "sessions": study.n_sessions,
                "completed": study.n_completed,
                "pilot": study.n_pilot,
            }
        )
    return rows


def study_live_counts(study: Study, *, now=None, include_pilot: bool = False) -> dict:
    """Counts for the dashboard's live panel (polled every few seconds): real sessions, or
    with ``include_pilot`` the pilot sessions too; ``pilot_sessions`` counts those apart."""
    now = now or timezone.now()
    sessions = StudySession.objects.filter(study=study).data(include_pilot=include_pilot)
    in_progress = sessions.filter(status=StudySession.Status.IN_PROGRESS)
    window = timedelta(minutes=study.resume_window_minutes)
    return {
        "active_now": in_progress.filter(last_seen_at__gte=now - ACTIVE_WITHIN).count(),
        "in_progress": in_progress.filter(last_seen_at__gte=now - window).count(),
        "completed": sessions.filter(status=StudySession.Status.COMPLETED).count(),
        "abandoned": sessions.filter(status=StudySession.Status.ABANDONED).count()
        + in_progress.filter(last_seen_at__lt=now - window).count(),
        "declined": ConsentRefusal.objects.filter(study=study).count(),
        "poor_timing": sessions.filter(poor_timing=True).count(),
        "moves": MoveEvent.objects.filter(
            pilot_q("session__", include_pilot=include_pilot),
            session__study=study,
            phase=MoveEvent.Phase.MAIN,
        ).count(),
        "surveys": SurveyResponse.objects.filter(
            pilot_q("session__", include_pilot=include_pilot), session__study=study
        ).count(),
        "pilot_sessions": StudySession.objects.filter(study=study).pilots().count(),
        "at": now.isoformat(),
    }


EXPORT_COLUMNS = [
    "record",
    "participant_key",
    "source",
    "session",
    "session_status",
    "counterbalance",
    "poor_timing",
    "pilot",
    "phase",
    "instance_position",
    "instance_interval_s",
    "trial",
    "move_index",
    "action",
    "outcome",
    "move_correct",
    "response",
    "response_correct",
    "onset_ms",
    "response_ts_ms",
    "latency_ms",
    "time_origin_ms",
    "scheduled_ms",
    "extra_presses",
    "interrupted",
    "item",
    "value",
]
"""Columns of the long-format export: one row per move (``record = move``) and one per survey
answer (``record = survey``; then ``item`` and ``value`` are filled and the move columns are
empty)."""


def _export_sessions(study: Study, include_pilot: bool):
    return StudySession.objects.filter(study=study).data(include_pilot=include_pilot)


def study_export_rows(
    study: Study, *, include_practice: bool = False, include_pilot: bool = False
) -> Iterator[dict]:
    """Every move with its response, then every survey answer, in long format. Pilot
    sessions (staff's pilot link) only with ``include_pilot`` (then the ``pilot`` column
    says which)."""
    sessions = {
        s.pk: s for s in _export_sessions(study, include_pilot).select_related("participant")
    }

    def base(session: StudySession) -> dict:
        return {
            "participant_key": session.participant.key,
            "source": session.participant.source,
            "session": str(session.public_id),
            "session_status": session.status,
            "counterbalance": session.counterbalance,
            "poor_timing": session.poor_timing,
            "pilot": session.pilot,
        }

    moves = MoveEvent.objects.filter(session_id__in=list(sessions)).order_by(
        "session_id", "phase", "instance", "trial", "move"
    )
    if not include_practice:
        moves = moves.filter(phase=MoveEvent.Phase.MAIN)
    for event in moves.iterator(chunk_size=2000):
        session = sessions[event.session_id]
        yield {
            "record": "move",
            **base(session),
            "phase": event.phase,
            "instance_position": event.instance,
            "instance_interval_s": event.interval_s,
            "trial": event.trial,
            "move_index": event.move,
            "action": event.action,
            "outcome": event.outcome,
            "move_correct": event.correct,
            "response": event.response,
            "response_correct": event.response_correct,
            "onset_ms": event.onset_ms,
            "response_ts_ms": event.response_ts_ms,
            "latency_ms": None if event.latency_ms is None else float(event.latency_ms),
            "time_origin_ms": event.time_origin_ms,
            "scheduled_ms": event.scheduled_ms,
            "extra_presses": event.extra_presses,
            "interrupted": event.interrupted,
        }
    for survey in SurveyResponse.objects.filter(session_id__in=list(sessions)).order_by(
        "session_id", "instance"
    ):
        session = sessions[survey.session_id]
        for item, value in survey.answers.items():
            yield {
                "record": "survey",
                **base(session),
                "instance_position": survey.instance,
                "instance_interval_s": survey.interval_s,
                "item": item,
                "value": value,
            }


def study_sessions_table(study: Study, *, include_pilot: bool = False) -> list[StudySession]:
    return list(
        _export_sessions(study, include_pilot)
        .select_related("participant")
        .annotate(n_moves=Count("moves", filter=Q(moves__phase=MoveEvent.Phase.MAIN)))
        .order_by("-started_at")
    )


def errp_decoding_figures(*, game: str = "maze") -> list[dict]:
    """ErrP decoding figures comparable to manual labelling, from stored decoder evaluations.

    The contract the lab side fills (issue "lab side of the platform"): one dict per stored
    evaluation of a decoder on ``game``, with

    - ``source``: ``"simulated cohort"`` or ``"lab sessions"`` (shown as a label, always);
    - ``label``: e.g. ``"10-fold CV, 12 simulated subjects"``;
    - ``n_subjects`` (int), ``evaluated_at`` (datetime or ISO string);
    - ``tpr_correct``: fraction of correct moves decoded as "no ErrP" (specificity);
    - ``tpr_incorrect``: fraction of wrong moves decoded as "ErrP" (sensitivity);
    - ``latency_ms``: time from the move's onset until the label is available (epoch end plus
      decoding time), or None.

    The evaluations are the ``errp_figures`` that finished decoder and subjectivity jobs
    store with their result (:mod:`eeg.labelling`: out-of-fold decoded labels, the epoch's
    end after the onset plus the measured single-epoch decoding time), newest first, the
    newest only of each game, pace and settings (:func:`jobs.selectors.comparison_key`). With
    none stored this is an empty list and the comparison page says so; nothing is made up
    in their place.
    """
    from jobs.selectors import decoding_evaluations

    return [
        {
            "source": figure["source"],
            "label": f"ErrP, {figure['label']} (job {job.pk})",
            "n_subjects": figure["n_subjects"],
            "evaluated_at": job.finished_at,
            "tpr_correct": figure.get("tpr_correct"),
            "tpr_incorrect": figure.get("tpr_incorrect"),
            "latency_ms": figure.get("latency_ms"),
            "job": job.pk,
        }
        for job, figure in decoding_evaluations(game=game)
    ]


def participant_withdrew(*, study: Study, key: str) -> bool:
    """Whether the person with this key withdrew from the study (their data are gone)."""
    return Participant.objects.filter(study=study, key=key, withdrawn_at__isnull=False).exists()


def participants_of(study: Study, limit: int = 500) -> list[dict]:
    """The staff participants page: one row per participant, newest first."""
    rows = []
    participants = (
        Participant.objects.filter(study=study)
        .select_related("session")
        .order_by("-created_at", "-id")[:limit]
    )
    for p in participants:
        session = getattr(p, "session", None) if p.withdrawn_at is None else None
        rows.append(
            {
                "id": p.pk,
                "ref": f"#{p.pk} {p.source}:{p.key[:8]}",
                "source": p.source,
                "created_at": p.created_at,
                "status": "withdrawn" if p.withdrawn_at else (session.status if session else "—"),
                "withdrawn_at": p.withdrawn_at,
                "moves": session.moves.count() if session else 0,
                "pilot": bool(session and session.pilot),
            }
        )
    return rows


def quota_use(study: Study) -> list[dict]:
    """Each source with a quota: participants admitted (not withdrawn) against it."""
    from django.db.models import Count

    counts = dict(
        Participant.objects.filter(study=study, withdrawn_at__isnull=True)
        .exclude(pilot_q("session__", pilot=True))
        .values_list("source")
        .annotate(n=Count("id"))
        .values_list("source", "n")
    )
    return [
        {"source": source, "quota": quota, "admitted": counts.get(source, 0)}
        for source, quota in sorted((study.quotas or {}).items())
    ]
