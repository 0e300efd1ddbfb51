"""URLs of the manual-labelling study (participant pages, participant API, staff pages)."""

from django.urls import path

from studies import api, staff, views

app_name = "studies"

PARTICIPANT_API_ROUTE = "study/<slug:slug>/api/"
"""Where the participant API lives: every path under it is served by
``config.participant_asgi`` (bearer tokens, no cookies), an unknown endpoint with a JSON 404."""
PARTICIPANT_API_VIEWS = {
    "session": api.session_view,
    "records": api.records_view,
    "complete": api.complete_view,
}
"""The participant API's endpoints (``api-<name>`` in this namespace): the one table the
URLs and the participant handler read."""

urlpatterns = [
    # participants
    path("study/<slug:slug>/", views.entry, name="entry"),
    path("study/<slug:slug>/consent/", views.consent, name="consent"),
    path("study/<slug:slug>/resume/", views.resume, name="resume"),
    path("study/<slug:slug>/run/", views.run, name="run"),
    # participant API (bearer token)
    *(
        path(PARTICIPANT_API_ROUTE + name, view, name=f"api-{name}")
        for name, view in PARTICIPANT_API_VIEWS.items()
    ),
    # staff
    path("staff/studies/", staff.studies_index, name="staff-index"),
    path("staff/studies/new/", staff.study_new, name="staff-new"),
    path("staff/studies/<slug:slug>/edit/", staff.study_edit, name="staff-edit"),
    path("staff/studies/<slug:slug>/", staff.study_dashboard, name="staff-dashboard"),
    path("staff/studies/<slug:slug>/live.json", staff.study_live, name="staff-live"),
    path(
        "staff/studies/<slug:slug>/participants/",
        staff.study_participants,
        name="staff-participants",
    ),
    path(
        "staff/studies/<slug:slug>/participants/<int:participant_id>/withdraw/",
        staff.participant_withdraw_view,
        name="staff-withdraw",
    ),
    path("staff/studies/<slug:slug>/comparison/", staff.study_comparison, name="staff-comparison"),
    path("staff/studies/<slug:slug>/export.csv", staff.study_export_csv, name="export-csv"),
    path("staff/studies/<slug:slug>/export.json", staff.study_export_json, name="export-json"),
    path(
        "staff/studies/<slug:slug>/sessions.csv",
        staff.study_export_sessions_csv,
        name="export-sessions",
    ),
]
