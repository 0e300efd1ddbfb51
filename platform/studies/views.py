"""Participant pages: entry (consent, preview, resume), the study page shell, completion.

Every page here is served cross-origin isolated (COOP ``same-origin`` + COEP ``require-corp``)
so that the study page gets the browser's fine timers, with a strict Content-Security-Policy
that lets only the allowed MTurk hosts frame it (ExternalQuestion runs in an iframe) and
receive its completion form.

Participant pages set no cookies. Their forms are protected against cross-site request
forgery without one: each form carries a signed, time-limited token that only its own page
hands out (the entry blob), and a POST is refused unless the browser's Fetch Metadata /
``Origin`` headers say it came from this site (OWASP's recommended defence). Django's
cookie-based CSRF check cannot be used here: inside MTurk's iframe the CSRF cookie is a
third-party cookie, which Safari (and Chrome when a user blocks them) never sends.
"""

from __future__ import annotations

from functools import wraps
from urllib.parse import urlencode

from django.conf import settings
from django.core import signing
from django.http import HttpResponseRedirect
from django.shortcuts import render
from django.urls import reverse
from django.views.decorators.cache import never_cache
from django.views.decorators.csrf import csrf_exempt
from django.views.decorators.http import require_GET, require_POST

from core.ratelimit import caller_address
from studies import ratelimit, selectors, services
from studies.crowd import Entry, EntryError, parse_entry, pilot_entry
from studies.db_gate import db_gate, wait_page
from studies.keys import resume_code_matches, token_hash
from studies.models import StudySession

ENTRY_SALT = "studies.entry"
ENTRY_MAX_AGE = 24 * 3600


def participant_page(view):
    """Serve a participant page cross-origin isolated, uncached, framable only by MTurk."""

    @wraps(view)
    def wrapped(request, *args, **kwargs):
        response = view(request, *args, **kwargs)
        hosts = " ".join(settings.STUDIES_MTURK_SUBMIT_HOSTS)
        response["Cross-Origin-Opener-Policy"] = "same-origin"
        response["Cross-Origin-Embedder-Policy"] = "require-corp"
        response["Cross-Origin-Resource-Policy"] = "same-origin"
        response["Content-Security-Policy"] = (
            "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
            f"connect-src 'self'; form-action 'self' {hosts}; frame-ancestors 'self' {hosts}; "
            "base-uri 'none'; object-src 'none'"
        )
        response.xframe_options_exempt = True  # framing is governed by frame-ancestors above
        response["Cache-Control"] = "no-store"
        return response

    return wrapped


def cross_site(request) -> str | None:
    """Why a POST looks cross-site (None when it came from this site's own pages).

    Browsers send ``Sec-Fetch-Site`` and ``Origin`` with every form POST; clients that send
    neither are not browsers and carry no victim's credentials.
    """
    fetch_site = request.headers.get("Sec-Fetch-Site")
    if fetch_site is not None and fetch_site not in ("same-origin", "none"):
        return f"Sec-Fetch-Site is {fetch_site}"
    origin = request.headers.get("Origin")
    if origin is not None:
        own = f"{request.scheme}://{request.get_host()}"
        if origin != own and origin not in settings.CSRF_TRUSTED_ORIGINS:
            return f"Origin {origin} is not {own}"
    return None


def same_site_post(view):
    """Refuse cross-site form posts (see the module docstring); the form's signed token is
    checked by the view itself."""

    @wraps(view)
    def wrapped(request, *args, **kwargs):
        reason = cross_site(request)
        if reason is not None:
            return _page(
                request,
                "message.html",
                {
                    "title": "Request refused",
                    "message": (
                        "This form can only be sent from the study's own page. Please open the study "
                        "link again."
                    ),
                },
                status=403,
            )
        return view(request, *args, **kwargs)

    return wrapped


def _client_address(request) -> str:
    return caller_address(request)  # through trusted proxies; an IPv6 client by its /64


def _page(request, template: str, context: dict, status: int = 200):
    return render(request, f"studies/{template}", context, status=status)


def _closed(request, slug: str):
    return _page(
        request,
        "message.html",
        {
            "title": "Study not available",
            "message": (
                "This study is not open at the moment. Please check the link you were given."
            ),
            "slug": slug,
        },
        status=404,
    )


def _limited(request, verdict):
    """429 with ``Retry-After`` and a page saying when to retry (``db_gate.wait_page``), so
    a room of people behind one address waits a few seconds instead of seeing a failed
    start."""
    return wait_page(request, retry_after=verdict.retry_after, status=429)


def _run_url(study, token: str, entry: Entry) -> str:
    fragment = {"t": token}
    if entry.assignment_id:
        fragment["a"] = entry.assignment_id
    return reverse("studies:run", args=[study.slug]) + "#" + urlencode(fragment)


def _withdrawn_page(request):
    return _page(
        request,
        "message.html",
        {
            "title": "You withdrew from this study",
            "message": (
                "Your data were deleted when you withdrew, and the study cannot be taken again."
            ),
        },
        status=410,
    )


def _existing_session_page(request, study, session: StudySession, entry: Entry):
    services.session_expire_if_stale(session=session)
    if session.status == StudySession.Status.COMPLETED:
        # Reached by the worker id alone (anyone who knows it can open this link): the
        # completion code is shown only to the session's own token (the study page, the
        # participant API), never here.
        return _page(
            request,
            "already_done.html",
            {"study": study, "source": session.participant.source},
        )
    if session.status == StudySession.Status.ABANDONED:
        return _page(
            request,
            "message.html",
            {
                "title": "Session expired",
                "message": (
                    "You started this study earlier but did not finish it in time, and it cannot be "
                    "taken twice. If you came from a crowd platform, please return the task there."
                ),
            },
            status=410,
        )
    blob = signing.dumps(entry.as_signed_payload(), salt=ENTRY_SALT, compress=True)
    return _page(request, "resume.html", {"study": study, "entry": blob})


@never_cache
@require_GET
@participant_page
@db_gate(json=False, arrival=True)
def entry(request, slug: str):
    """``/study/<slug>/``: preview (MTurk), consent, resume or "already done". A staff pilot
    link (``?pilot=<signed token>``) opens the study even before it is active."""
    pilot = request.GET.get("pilot")
    study = selectors.study_get(slug=slug, active_only=not pilot)
    if study is None:
        return _closed(request, slug)
    if pilot and not study.is_active:
        try:  # a draft opens to a valid pilot link only; to anyone else it is simply closed
            pilot_entry(slug, pilot)
        except EntryError:
            return _closed(request, slug)
    verdict = ratelimit.hit("entry", _client_address(request))
    if not verdict.allowed:
        return _limited(request, verdict)
    try:
        parsed = pilot_entry(slug, pilot) if pilot else parse_entry(request.GET)
    except EntryError as error:
        return _page(
            request,
            "message.html",
            {
                "title": "This link is incomplete",
                "message": (f"{error}. Please open the study from the platform again."),
            },
            status=400,
        )
    if parsed.preview:
        return _page(request, "preview.html", {"study": study})
    if parsed.key:
        if selectors.participant_withdrew(study=study, key=parsed.key):
            return _withdrawn_page(request)
        session = selectors.session_of_participant(study=study, key=parsed.key)
        if session is not None:
            return _existing_session_page(request, study, session, parsed)
    blob = signing.dumps(parsed.as_signed_payload(), salt=ENTRY_SALT, compress=True)
    context = {"study": study, "entry": blob, "source": parsed.source}
    return _page(request, "consent.html", {**context, **selectors.study_duration(study)})


def _signed_entry(request) -> Entry | None:
    try:
        data = signing.loads(request.POST.get("entry", ""), salt=ENTRY_SALT, max_age=ENTRY_MAX_AGE)
    except signing.BadSignature:
        return None
    return Entry.from_signed_payload(data)


def _stale_form(request):
    return _page(
        request,
        "message.html",
        {
            "title": "Please start again",
            "message": ("This page is too old. Please open the study link again."),
        },
        status=400,
    )


@never_cache
@csrf_exempt  # cookie-less CSRF protection instead: same_site_post + the signed entry token
@require_POST
@participant_page
@same_site_post
@db_gate(json=False, arrival=True)
def consent(request, slug: str):
    """The consent form's answer: decline (record only the refusal) or start the session."""
    verdict = ratelimit.hit("entry", _client_address(request))
    if not verdict.allowed:
        return _limited(request, verdict)
    entry_data = _signed_entry(request)
    study = selectors.study_get(slug=slug, active_only=not (entry_data and entry_data.pilot))
    if study is None:
        return _closed(request, slug)
    if entry_data is None:
        return _stale_form(request)
    decision = request.POST.get("decision")
    if decision == "decline":
        services.consent_refusal_record(study=study, source=entry_data.source)
        return _page(request, "declined.html", {"study": study, "source": entry_data.source})
    if decision != "accept":
        return _page(
            request,
            "message.html",
            {
                "title": "Please choose",
                "message": ("Please go back and choose whether you agree to take part."),
            },
            status=400,
        )
    # New sessions per address (each draws a plan): a room behind one NAT fits, a script
    # minting sessions does not; past it the same "please retry" page.
    verdict = ratelimit.hit("start", _client_address(request))
    if not verdict.allowed:
        return _limited(request, verdict)
    try:
        session, token = services.session_start(
            study=study, source=entry_data.source, key=entry_data.key, crowd=entry_data.crowd,
            pilot=entry_data.pilot,
        )  # fmt: skip
    except services.AlreadyParticipated as already:
        session = StudySession.objects.filter(participant=already.participant).first()
        if already.participant.withdrawn_at is not None or session is None:
            return _withdrawn_page(request)
        return _existing_session_page(request, study, session, entry_data)
    except services.StudyFull:
        return _page(
            request,
            "message.html",
            {
                "title": "This study is full",
                "message": (
                    "Every place for participants from your platform is taken. Thank you for "
                    "your interest; please return the task on your platform."
                ),
            },
        )
    return HttpResponseRedirect(_run_url(study, token, entry_data), status=303)


@never_cache
@csrf_exempt  # cookie-less CSRF protection instead: same_site_post + the signed entry token
@require_POST
@participant_page
@same_site_post
@db_gate(json=False, arrival=True)
def resume(request, slug: str):
    """A returning participant (on any device) continues their session with a new token."""
    study = selectors.study_get(slug=slug, active_only=False)
    if study is None:
        return _closed(request, slug)
    verdict = ratelimit.hit("entry", _client_address(request))
    if not verdict.allowed:
        return _limited(request, verdict)
    entry_data = _signed_entry(request)
    if entry_data is None or not entry_data.key:
        return _stale_form(request)
    session = selectors.session_of_participant(study=study, key=entry_data.key)
    if session is None:
        return _stale_form(request)
    # The worker id alone (anyone can type it into a link) never moves a session: the
    # browser that holds its token, or the participant's resume code, must come with it.
    held = request.POST.get("token", "")
    same_browser = bool(held) and token_hash(held) == session.token_hash
    if not same_browser and not resume_code_matches(
        session.public_id, request.POST.get("code", "")
    ):
        blob = request.POST.get("entry", "")
        wrong = bool(request.POST.get("code", "").strip())
        return _page(
            request,
            "resume.html",
            {"study": study, "entry": blob, "code_error": wrong, "code_needed": True},
            status=403 if wrong else 400,
        )
    try:
        token = services.session_resume(session=session)
    except services.SessionClosed:
        return _existing_session_page(request, study, session, entry_data)
    return HttpResponseRedirect(_run_url(study, token, entry_data), status=303)


@never_cache
@require_GET
@participant_page
@db_gate(json=False, arrival=True)
def run(request, slug: str):
    """The study page: a shell; ``studies/run.js`` does the rest through the participant API."""
    study = selectors.study_get(slug=slug, active_only=False)
    if study is None:
        return _closed(request, slug)
    return _page(request, "run.html", {"study": study})
