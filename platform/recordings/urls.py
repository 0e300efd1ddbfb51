from django.urls import path

from recordings import api, views

app_name = "recordings"
urlpatterns = [
    path("api/recordings/", api.recordings_collection, name="api-collection"),
    path("api/recordings/<int:recording_id>/", api.recording_item, name="api-item"),
    path("api/recordings/<int:recording_id>/file", api.recording_file, name="api-file"),
    path("recordings/", views.recording_index, name="index"),
    path("recordings/upload/", views.recording_upload_page, name="upload"),
    path("recordings/file-formats.json", views.recording_file_formats, name="file-formats"),
    path("recordings/export-bids/", views.recording_export_bids, name="export-bids"),
    path("recordings/<int:recording_id>/", views.recording_detail, name="detail"),
    path("recordings/<int:recording_id>/original", views.recording_original, name="original"),
]
