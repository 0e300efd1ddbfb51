from django.urls import path

from jobs import api

app_name = "jobs-api"
urlpatterns = [
    path("", api.jobs_collection, name="collection"),
    path("<int:job_id>/", api.job_item, name="item"),
    path("<int:job_id>/cancel", api.job_cancel_api, name="cancel"),
    path("<int:job_id>/files/<str:name>", api.job_file, name="file"),
]
