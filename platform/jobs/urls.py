from django.urls import path

from jobs import views

app_name = "jobs"
urlpatterns = [
    path("", views.job_index, name="index"),
    path("start/", views.job_start, name="start"),
    path("start-on-sessions/", views.job_start_on_sessions, name="start-on-sessions"),
    path("workers/", views.workers, name="workers"),
    path("workers.json", views.workers_json, name="workers-json"),
    path("<int:job_id>/", views.job_detail, name="detail"),
    path("<int:job_id>.json", views.job_json, name="json"),
    path("<int:job_id>/cancel/", views.job_cancel_view, name="cancel"),
    path("<int:job_id>/files/<str:name>", views.job_artifact, name="artifact"),
]
