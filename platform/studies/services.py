"""Writes of the studies app (HackSoft style: keyword-only, one purpose each, atomic).

A participant's life: :func:`session_start` (after consent: participant key, counterbalanced
order, the whole move plan, a bearer token) or :func:`consent_refusal_record`; then
:func:`records_ingest` for every batch the browser sends (idempotent: a record already held is
counted as a duplicate, never stored twice); :func:`session_resume` when they come back on
another device; :func:`session_complete` once the server holds every move and survey.
"""

from __future__ import annotations

import logging
import math
import secrets
from dataclasses import dataclass, field
from datetime import timedelta
from decimal import ROUND_HALF_EVEN, Decimal

from django.db import IntegrityError, connection, transaction
from django.db.models import Count, F
from django.utils import timezone

from studies.browser_timing import (
    add_frame_reports,
    browser_from_user_agent,
    frame_statistics,
    os_from_user_agent,
    timing_problems,
)
from studies.keys import new_token, participant_key
from studies.models import (
    AuditEntry,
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
from studies.move_plans import session_plan
from studies.plausibility import arrival_reasons, implausible_reasons
from studies.selectors import PlanIndex, plan_index
from studies.validation import (
    MoveRecord,
    PayloadError,
    SurveyRecord,
    TimingRecord,
    check_survey_answers,
)

logger = logging.getLogger(__name__)

TOUCH_EVERY = timedelta(seconds=20)
"""``last_seen_at`` is written at most this often per session (it decides abandonment)."""
LATENCY_STEP = Decimal("0.1")


class AlreadyParticipated(Exception):
    """This person (participant key) already has a session in this study."""

    def __init__(self, participant: Participant) -> None:
        super().__init__(f"participant {participant} already took part")
        self.participant = participant


class StudyFull(Exception):
    """The study has admitted as many participants from this source as its quota allows."""

    def __init__(self, source: str, quota: int) -> None:
        super().__init__(f"the {source} quota of {quota} participants is reached")
        self.source, self.quota = source, quota


class SessionClosed(Exception):
    """The session is completed or abandoned and takes no new data."""

    def __init__(self, status: str) -> None:
        super().__init__(f"the session is {status}")
        self.status = status


class TooManyBatches(Exception):
    """A new batch number beyond what the session's plan can need (a flood of receipts)."""

    def __init__(self, batch: int, budget: int) -> None:
        super().__init__(
            f"batch {batch} is beyond this session's {budget} batches; re-send an earlier "
            "batch number or stop"
        )
        self.batch, self.budget = batch, budget


class Implausible(Exception):
    """Completion was asked for moves no person can have watched (a bot); flagged for staff."""

    def __init__(self, reasons: list[str]) -> None:
        super().__init__("; ".join(reasons))
        self.reasons = reasons


@dataclass
class Incomplete(Exception):
    """Completion was asked for before the server held everything."""

    missing_moves: int
    missing_surveys: list[int] = field(default_factory=list)

    def __str__(self) -> str:
        return f"{self.missing_moves} moves and surveys {self.missing_surveys} are missing"


def _lock_session(session_id: int) -> str:
    """Lock a session row for this transaction and return its status, in one statement.

    The lock is taken by a write (touching ``last_seen_at``, ``RETURNING`` the status), not
    ``SELECT ... FOR UPDATE``: on PostgreSQL both lock the row, and on SQLite (which has no
    row locks) a transaction that starts with a write takes the database's write lock at once
    and so waits its turn, where one that read first would fail with "database is locked"
    when it tried to write while another writer was committing.

    Raises
    ------
    StudySession.DoesNotExist
        No session has this id.
    """
    table = StudySession._meta.db_table
    seen = connection.ops.adapt_datetimefield_value(timezone.now())
    with connection.cursor() as cursor:
        cursor.execute(
            f'UPDATE "{table}" SET "last_seen_at" = %s WHERE "id" = %s RETURNING "status"',
            [seen, session_id],
        )
        row = cursor.fetchone()
    if row is None:
        raise StudySession.DoesNotExist(f"study session {session_id}")
    return row[0]


def _receipt_record(*, session_id: int, batch: int, records: int, stored: int) -> None:
    """Log one delivery of a batch in one statement: a new :class:`BatchReceipt`, or a
    re-delivery counted on the one held (``deliveries + 1``, what it newly stored added)."""
    table = BatchReceipt._meta.db_table
    now = connection.ops.adapt_datetimefield_value(timezone.now())
    with connection.cursor() as cursor:
        cursor.execute(
            f'INSERT INTO "{table}" ("session_id", "batch", "records", "stored", "duplicates", '
            '"deliveries", "first_received_at", "last_received_at") '
            "VALUES (%s, %s, %s, %s, %s, 1, %s, %s) "
            'ON CONFLICT ("session_id", "batch") DO UPDATE SET '
            f'"deliveries" = "{table}"."deliveries" + 1, '
            f'"stored" = "{table}"."stored" + excluded."stored", '
            '"last_received_at" = excluded."last_received_at"',
            [session_id, batch, records, stored, records - stored, now, now],
        )


def _placeholders(values: list) -> str:
    return ", ".join(["%s"] * len(values))


_MOVE_COLUMNS = (
    "seq", "phase", "instance", "interval_s", "trial", "move", "action", "outcome", "correct",
    "onset_ms", "scheduled_ms", "time_origin_ms", "response", "response_ts_ms", "latency_ms",
    "extra_presses", "interrupted",
)  # fmt: skip
"""The columns of a :class:`MoveEvent` a record fills, in the order of its row tuple."""
_MOVE_INSERT_COLUMNS = ("session_id", *_MOVE_COLUMNS, "received_at")
_MOVES_INSERT_SQL = (
    f'INSERT INTO "{MoveEvent._meta.db_table}" ('
    + ", ".join(f'"{column}"' for column in _MOVE_INSERT_COLUMNS)
    + f") VALUES ({_placeholders(_MOVE_INSERT_COLUMNS)}) ON CONFLICT DO NOTHING"
)


def _moves_insert(*, session_id: int, rows: list[tuple]) -> None:
    """Insert new :class:`MoveEvent` rows in one ``executemany`` (one round trip: psycopg
    pipelines it; ``ON CONFLICT DO NOTHING``: a concurrent delivery of the same moves on
    another connection stores them once).

    ``rows`` are tuples in :data:`_MOVE_COLUMNS` order. This is ``bulk_create`` without
    building model instances and compiling the insert per batch, which cost more than the
    database's own work on the records path; the values are adapted by the fields
    themselves where the backends differ (the decimal latency, the timestamp).
    """
    latency = MoveEvent._meta.get_field("latency_ms")
    received = connection.ops.adapt_datetimefield_value(timezone.now())
    index = _MOVE_COLUMNS.index("latency_ms")
    params = []
    for row in rows:
        row = list(row)
        row[index] = latency.get_db_prep_save(row[index], connection)
        params.append([session_id, *row, received])
    with connection.cursor() as cursor:
        cursor.executemany(_MOVES_INSERT_SQL, params)


# ------------------------------------------------------------------ consent and sessions
def consent_refusal_record(*, study: Study, source: str) -> ConsentRefusal:
    """Record that someone declined consent: the fact, the time and the link type only."""
    return ConsentRefusal.objects.create(study=study, source=source)


def _least_used_order(study: Study) -> int:
    """The permutation of the intervals with the fewest live or completed sessions.

    Abandoned sessions do not count, so drop-outs do not unbalance the design (the "balanced
    randomiser" researchers know from Gorilla / JATOS).
    """
    from studies.move_plans import counterbalanced_order

    n_orders = math.factorial(len(study.intervals_s))
    used = dict(
        StudySession.objects.filter(study=study)
        .exclude(status=StudySession.Status.ABANDONED)
        .values_list("counterbalance")
        .annotate(n=Count("id"))
    )
    if n_orders > 720:  # pragma: no cover - validation caps intervals at 6
        return counterbalanced_order(len(study.intervals_s), study.sessions_assigned)[0]
    return min(range(n_orders), key=lambda index: (used.get(index, 0), index))


@transaction.atomic
def session_start(
    *,
    study: Study,
    source: str,
    key: str | None = None,
    crowd: dict | None = None,
    pilot: bool = False,
) -> tuple[StudySession, str]:
    """Admit a consenting participant: key, counterbalanced order, move plan, token.

    Parameters
    ----------
    study : Study
    source : str
        ``"prolific"``, ``"mturk"`` or ``"anonymous"``.
    key : str or None
        The participant key, :func:`studies.keys.participant_key` of the crowd platform's
        worker id (the id itself never reaches this function); ``None`` for an anonymous
        link, which gets the key of a random id.
    crowd : dict or None
        Non-identifying platform context (study/HIT id, submit URL, HMACs of assignment ids).
    pilot : bool
        A staff pilot run: the session is kept apart from the real data, and no quota applies.

    Returns
    -------
    session : StudySession
    token : str
        The bearer token for the participant API; only its hash is stored.

    Raises
    ------
    AlreadyParticipated
        When this worker already has a session in the study (completed or not).
    """
    from studies.move_plans import counterbalanced_order

    if source not in Participant.Source.values:
        raise ValueError(f"unknown source {source!r}")
    if key is None:
        source = Participant.Source.ANONYMOUS
        key = participant_key(source=source, worker_id=secrets.token_hex(16))
    # Lock the study row with a write (see _lock_session): concurrent starts pick their
    # orders one after the other.
    Study.objects.filter(pk=study.pk).update(sessions_assigned=F("sessions_assigned") + 1)
    study = Study.objects.get(pk=study.pk)
    try:
        with transaction.atomic():
            quota = None if pilot else _quota(study, source)
            if quota is not None:
                # The study row, locked until this participant is stored: concurrent arrivals
                # are counted one after the other, so a quota is never overshot.
                Study.objects.select_for_update().filter(pk=study.pk).first()
                admitted = (
                    Participant.objects.filter(
                        study=study, source=source, withdrawn_at__isnull=True
                    )
                    .exclude(pilot_q("session__", pilot=True))
                    .count()
                )
                if (
                    admitted >= quota
                    and not Participant.objects.filter(study=study, key=key).exists()
                ):
                    raise StudyFull(source, quota)
            participant = Participant.objects.create(study=study, key=key, source=source)
    except IntegrityError:
        raise AlreadyParticipated(Participant.objects.get(study=study, key=key)) from None
    counterbalance = _least_used_order(study)
    _, order = counterbalanced_order(len(study.intervals_s), counterbalance)
    seed = secrets.randbits(62)
    plan = session_plan(
        maze=study.maze,
        intervals_s=study.intervals_s,
        order=order,
        trials_per_instance=study.trials_per_instance,
        p_correct=study.p_correct,
        max_moves=study.max_moves_per_trial,
        practice_moves=study.practice_moves,
        seed=seed,
    )
    token, hashed = new_token()
    session = StudySession.objects.create(
        study=study,
        participant=participant,
        token_hash=hashed,
        counterbalance=counterbalance,
        order=[float(study.intervals_s[i]) for i in order],
        seed=seed,
        plan=plan,
        crowd=crowd or {},
        last_seen_at=timezone.now(),
        pilot=pilot,
    )
    return session, token


def session_resume(*, session: StudySession) -> str:
    """Give a returning participant a new token (the old one stops working).

    Raises
    ------
    SessionClosed
        When the session is completed or abandoned (a lapsed one is marked abandoned).
    """
    session_expire_if_stale(session=session)  # committed even though we raise below
    with transaction.atomic():
        status = _lock_session(session.pk)
        if status != StudySession.Status.IN_PROGRESS:
            raise SessionClosed(status)
        token, hashed = new_token()
        StudySession.objects.filter(pk=session.pk).update(
            token_hash=hashed, resumes=F("resumes") + 1, last_seen_at=timezone.now()
        )
    return token


def session_expire_if_stale(*, session: StudySession, now=None) -> bool:
    """Mark an in-progress session abandoned once its resume window has passed.

    Returns True when the session is (now) abandoned.
    """
    if session.status == StudySession.Status.ABANDONED:
        return True
    if session.status != StudySession.Status.IN_PROGRESS:
        return False
    now = now or timezone.now()
    window = timedelta(minutes=session.study.resume_window_minutes)
    if session.last_seen_at + window >= now:
        return False
    updated = StudySession.objects.filter(
        pk=session.pk, status=StudySession.Status.IN_PROGRESS
    ).update(status=StudySession.Status.ABANDONED)
    if updated:
        logger.info("session %s abandoned (no contact for %s)", session.public_id, window)
    session.status = StudySession.Status.ABANDONED
    return True


def sessions_expire_stale(*, now=None) -> int:
    """Mark every in-progress session past its study's resume window abandoned."""
    now = now or timezone.now()
    count = 0
    for study in Study.objects.all():
        cutoff = now - timedelta(minutes=study.resume_window_minutes)
        count += StudySession.objects.filter(
            study=study, status=StudySession.Status.IN_PROGRESS, last_seen_at__lt=cutoff
        ).update(status=StudySession.Status.ABANDONED)
    return count


def session_touch(*, session: StudySession, resumed: bool = False) -> None:
    """Note that the participant's browser is here (at most every :data:`TOUCH_EVERY`).

    ``resumed``: the study page was (re)loaded; it counts as a resume once the session has
    been running (a page sends its environment report first thing after loading).
    """
    now = timezone.now()
    if resumed and session.timing_reports.exists():
        StudySession.objects.filter(pk=session.pk).update(
            last_seen_at=now, resumes=F("resumes") + 1
        )
        session.last_seen_at = now
        return
    if now - session.last_seen_at >= TOUCH_EVERY:
        StudySession.objects.filter(pk=session.pk).update(last_seen_at=now)
        session.last_seen_at = now


# ------------------------------------------------------------------ records
def _latency(onset: float, response_ts: float | None) -> Decimal | None:
    if response_ts is None:
        return None
    return Decimal(repr(response_ts - onset)).quantize(LATENCY_STEP, rounding=ROUND_HALF_EVEN)


def _planned_move(plan: PlanIndex, record: MoveRecord, field_name: str) -> tuple:
    """``(action, outcome, interval_s)`` of the planned move ``record`` reports."""
    try:
        if record.phase == MoveEvent.Phase.PRACTICE:
            if record.instance != 0 or record.trial != 0:
                raise PayloadError(f"{field_name}.trial", "practice has one trial, instance 0")
            return (*plan.practice[record.move], plan.practice_interval_s)
        interval, trials = plan.instances[record.instance]
        return (*trials[record.trial][record.move], interval)
    except IndexError:
        raise PayloadError(f"{field_name}.move", "is not a move of this session's plan") from None


@dataclass
class IngestResult:
    batch: int
    stored: int
    duplicates: int
    acked: list[int]

    def as_dict(self) -> dict:
        return {
            "batch": self.batch,
            "stored": self.stored,
            "duplicates": self.duplicates,
            "acked": self.acked,
        }


def _held(session: StudySession, records: list) -> tuple[set, set, set]:
    """What of this batch the server already holds: seqs, move keys, survey instances.

    One query per kind of record present in the batch (moves: their seqs and any move with
    the same trial and index - a superset of the repeats, narrowed in Python).
    """
    seqs: set[int] = set()
    moves: set[tuple] = set()
    surveys: set[int] = set()
    batch_moves = [r for r in records if isinstance(r, MoveRecord)]
    if batch_moves:
        seq_list = sorted({r.seq for r in batch_moves})
        trials = sorted({r.trial for r in batch_moves})
        move_list = sorted({r.move for r in batch_moves})
        with connection.cursor() as cursor:
            cursor.execute(
                'SELECT "seq", "phase", "instance", "trial", "move" '
                f'FROM "{MoveEvent._meta.db_table}" WHERE "session_id" = %s AND ('
                f'"seq" IN ({_placeholders(seq_list)}) OR ("trial" IN ({_placeholders(trials)}) '
                f'AND "move" IN ({_placeholders(move_list)})))',
                [session.pk, *seq_list, *trials, *move_list],
            )
            for seq, *key in cursor.fetchall():
                seqs.add(seq)
                moves.add(tuple(key))
    if any(isinstance(r, SurveyRecord) for r in records):
        for seq, instance in SurveyResponse.objects.filter(session=session).values_list(
            "seq", "instance"
        ):
            seqs.add(seq)
            surveys.add(instance)
    timings = [r.seq for r in records if isinstance(r, TimingRecord)]
    if timings:
        seqs |= set(
            TimingReport.objects.filter(session=session, seq__in=timings).values_list(
                "seq", flat=True
            )
        )
    return seqs, moves, surveys


@transaction.atomic
def records_ingest(*, session: StudySession, batch: int, records: list) -> IngestResult:
    """Store a validated batch of browser records, once each.

    A record is a duplicate when its ``seq`` is already held, or (moves, surveys) when the
    same move / instance is already held under another ``seq`` (a participant who came back
    on a second device); duplicates are acknowledged and ignored. Every record is checked
    against the session's plan first, so a bad record rejects the whole batch with nothing
    stored. Every delivery of a batch is logged in :class:`BatchReceipt`.

    Raises
    ------
    PayloadError
        A record does not fit the session (a move outside the plan, an unknown survey item).
    SessionClosed
        New moves or surveys for a completed session.
    TooManyBatches
        ``batch`` is larger than :func:`batch_budget` allows (nothing is stored, no receipt).
    """
    status = _lock_session(session.pk)
    plan = plan_index(session)
    budget = batch_budget(plan)
    if batch > budget:
        raise TooManyBatches(batch, budget)
    held_seqs, held_moves, held_surveys = _held(session, records)
    new_moves, new_surveys, new_timings = [], [], []
    for index, record in enumerate(records):
        f = f"records[{index}]"
        if isinstance(record, MoveRecord):
            natural = (record.phase, record.instance, record.trial, record.move)
            action, outcome, interval = _planned_move(plan, record, f)
            if record.seq in held_seqs or natural in held_moves:
                continue
            held_moves.add(natural)
            new_moves.append(
                (
                    record.seq, record.phase, record.instance, interval, record.trial,
                    record.move, action, outcome, outcome == "correct", record.onset,
                    record.scheduled, record.origin, record.response, record.response_ts,
                    _latency(record.onset, record.response_ts), record.extra_presses,
                    record.interrupted,
                )
            )  # fmt: skip
        elif isinstance(record, SurveyRecord):
            if record.instance >= len(plan.instances):
                raise PayloadError(f"{f}.instance", "is not an instance of this session")
            answers = check_survey_answers(
                record.answers, session.study.survey_items, f"{f}.answers"
            )
            if record.seq in held_seqs or record.instance in held_surveys:
                continue
            held_surveys.add(record.instance)
            new_surveys.append(
                SurveyResponse(
                    session=session,
                    seq=record.seq,
                    instance=record.instance,
                    interval_s=plan.instances[record.instance][0],
                    answers=answers,
                )
            )
        elif isinstance(record, TimingRecord) and record.seq not in held_seqs:
            new_timings.append(
                TimingReport(session=session, seq=record.seq, kind=record.kind, data=record.data)
            )
    if new_timings:
        _check_timing_budget(session, len(new_timings))
    stored = len(new_moves) + len(new_surveys) + len(new_timings)
    # A lapsed (abandoned) session still takes what its browser had not sent yet: data is
    # never thrown away. A completed one already holds every move and survey.
    if (new_moves or new_surveys) and status == StudySession.Status.COMPLETED:
        raise SessionClosed(status)

    if new_moves:
        _moves_insert(session_id=session.pk, rows=new_moves)
    if new_surveys:
        SurveyResponse.objects.bulk_create(new_surveys, ignore_conflicts=True)
    if new_timings:
        TimingReport.objects.bulk_create(new_timings, ignore_conflicts=True)
        _session_timing_update(session=session, new=new_timings, planned_moves=plan.main_moves)
    _receipt_record(session_id=session.pk, batch=batch, records=len(records), stored=stored)
    return IngestResult(
        batch=batch,
        stored=stored,
        duplicates=len(records) - stored,
        acked=[record.seq for record in records],
    )


BATCH_SLACK = 64
"""Batch numbers a session may use beyond one per record it can send (re-sends after lost
acknowledgements, reloads)."""


def batch_budget(plan: PlanIndex) -> int:
    """The largest batch number a session may send, which bounds its :class:`BatchReceipt`
    rows (one per ``(session, batch)``): the page numbers its batches 1, 2, 3 ... and every
    new batch carries at least one record not yet acknowledged, so a session never needs
    more batches than records: its planned moves (practice and main), a survey per instance,
    its timing reports, and :data:`BATCH_SLACK`.
    """
    records = len(plan.practice) + plan.main_moves + len(plan.instances)
    return records + _timing_budget(plan) + BATCH_SLACK


def _timing_budget(plan: PlanIndex) -> int:
    return 4 * (plan.trials + 2) + 32


def timing_report_budget(session: StudySession) -> int:
    """Most timing reports a session may store: an environment report per page load and a
    frame report per trial and part of a trial (a pause splits one), generously; a page
    that sends more is not the study's page (a flood would slow every participant)."""
    return _timing_budget(plan_index(session))


def _check_timing_budget(session: StudySession, adding: int) -> None:
    held = TimingReport.objects.filter(session=session).count()
    budget = timing_report_budget(session)
    if held + adding > budget:
        raise PayloadError(
            "records",
            f"too many timing reports for this session ({held} stored, {adding} more sent; "
            f"at most {budget})",
        )


def _session_timing_update(
    *, session: StudySession, new: list[TimingReport], planned_moves: int
) -> None:
    """Update the session's environment and frame statistics and the poor-timing flag from
    the batch's ``new`` reports only (running sums in ``frame_sums``): a batch costs the same
    whatever the session stored before it."""
    # Under the session lock: the current sums. The plan (the row's largest field, hundreds of
    # moves to decode) is not needed: its move count comes from the plan index.
    session = StudySession.objects.defer("plan").get(pk=session.pk)
    envs = sorted((r for r in new if r.kind == TimingReport.Kind.ENV), key=lambda r: r.seq)
    frames = [r.data for r in new if r.kind == TimingReport.Kind.FRAMES]
    fields = []
    if envs:
        env = envs[-1].data
        if envs[-1].seq >= session.frame_sums.get("env_seq", -1):
            session.user_agent = env["user_agent"]
            session.browser = env["browser"] or browser_from_user_agent(env["user_agent"])
            session.os = env["os"] or os_from_user_agent(env["user_agent"])
            session.cross_origin_isolated = env["coi"]
            session.frame_sums = {**session.frame_sums, "env_seq": envs[-1].seq}
        resolution = max(e.data["timer_res_ms"] for e in envs)
        session.timer_resolution_ms = max(session.timer_resolution_ms or 0.0, resolution)
        fields += ["user_agent", "browser", "os", "cross_origin_isolated", "timer_resolution_ms"]
    main = [f for f in frames if f["scope"] == "instance" and f["frames"] > 0]
    if main:
        session.frame_sums = add_frame_reports(session.frame_sums, main)
        stats = frame_statistics(session.frame_sums)
        session.frames = stats["frames"]
        session.frame_interval_mean_ms = round(stats["mean"], 3)
        session.frame_interval_sd_ms = round(stats["sd"], 3)
        session.frame_interval_p95_ms = round(stats["p95"], 3)
        session.frame_interval_max_ms = stats["max"]
        session.refresh_hz = stats["refresh_hz"]
        session.dropped_frames = stats["dropped"]
        session.late_onsets = stats["late_onsets"]
        session.hidden_count = stats["hidden"]
        fields += [
            "frames",
            "frame_interval_mean_ms",
            "frame_interval_sd_ms",
            "frame_interval_p95_ms",
            "frame_interval_max_ms",
            "refresh_hz",
            "dropped_frames",
            "late_onsets",
            "hidden_count",
        ]
    notes = timing_problems(session, planned_moves=planned_moves)
    session.poor_timing = bool(notes)
    session.timing_notes = notes
    fields += ["poor_timing", "timing_notes", "frame_sums"]
    session.save(update_fields=fields)


# ------------------------------------------------------------------ completion
@transaction.atomic
def session_complete(*, session: StudySession) -> StudySession:
    """Close the session once the server holds every planned move and every survey.

    Idempotent: completing a completed session returns it unchanged.

    Raises
    ------
    Incomplete
        With what is missing; the browser keeps sending and asks again.
    SessionClosed
        When the session was abandoned.
    """
    status = _lock_session(session.pk)
    session = StudySession.objects.get(pk=session.pk)
    if status == StudySession.Status.COMPLETED:
        return session
    if status == StudySession.Status.ABANDONED:
        raise SessionClosed(status)
    held = MoveEvent.objects.filter(session=session, phase=MoveEvent.Phase.MAIN).count()
    surveys = set(SurveyResponse.objects.filter(session=session).values_list("instance", flat=True))
    missing_surveys = [i for i in range(session.n_instances) if i not in surveys]
    missing_moves = session.planned_moves() - held
    if missing_moves or missing_surveys:
        raise Incomplete(missing_moves=missing_moves, missing_surveys=missing_surveys)
    # The server's clock first (nothing a client sends moves it), then the browser's.
    reasons = arrival_reasons(session, plan_index(session)) + implausible_reasons(session)
    if reasons:
        raise Implausible(reasons)  # the caller flags it (session_flag_implausible)
    now = timezone.now()
    session.status = StudySession.Status.COMPLETED
    session.completed_at = now
    session.last_seen_at = now
    session.save(update_fields=["status", "completed_at", "last_seen_at"])
    return session


def session_flag_implausible(*, session: StudySession, reasons: list[str]) -> None:
    """Record why a completion was refused, for the staff page (its own write: the refused
    completion's transaction is rolled back)."""
    StudySession.objects.filter(pk=session.pk).update(implausible=reasons)
    logger.warning("session %s: completion refused as implausible: %s", session.pk, reasons)


@transaction.atomic
def participant_erase(*, study: Study, key: str) -> int:
    """Delete everything held about one participant (a withdrawal or deletion request).

    Returns the number of participants deleted (0 or 1).
    """
    deleted = Participant.objects.filter(study=study, key=key).delete()[1]
    return int(deleted.get("studies.Participant", 0))


# --------------------------------------------------------------------------- quotas, withdrawal
def _quota(study: Study, source: str) -> int | None:
    value = (study.quotas or {}).get(source)
    return int(value) if isinstance(value, int) and not isinstance(value, bool) else None


def participant_ref(participant: Participant) -> str:
    """How the audit log names a participant: row id and the first characters of its key."""
    return f"#{participant.pk} {participant.source}:{participant.key[:8]}"


def participant_withdraw(
    *, participant: Participant, actor, reason: str = "", erase: bool = False
) -> AuditEntry:
    """Delete a participant's session and answers (moves, surveys, timing) and log it.

    ``erase=False`` (withdraw) keeps the participant row, marked withdrawn, so the same person
    is not admitted again and quotas do not count them; ``erase=True`` deletes the row (the
    key) too. Either way one :class:`AuditEntry` says who did it, when and how much went.
    All in one transaction: nothing is half deleted.
    """
    with transaction.atomic():
        sessions = StudySession.objects.filter(participant=participant)
        deleted = {
            "sessions": sessions.count(),
            "moves": MoveEvent.objects.filter(session__in=sessions).count(),
            "surveys": SurveyResponse.objects.filter(session__in=sessions).count(),
        }
        ref = participant_ref(participant)
        study = participant.study
        sessions.delete()  # moves and surveys cascade
        if erase:
            participant.delete()
        else:
            participant.withdrawn_at = timezone.now()
            participant.save(update_fields=["withdrawn_at"])
        return AuditEntry.objects.create(
            study=study,
            action=AuditEntry.Action.ERASE if erase else AuditEntry.Action.WITHDRAW,
            participant_ref=ref,
            actor=getattr(actor, "get_username", lambda: str(actor))(),
            reason=reason.strip()[:300],
            deleted=deleted,
        )
