"""URL map of the platform."""

from django.contrib import admin
from django.contrib.auth import views as auth_views
from django.urls import include, path

from core.openapi import openapi_view

urlpatterns = [
    path("api/openapi.json", openapi_view, name="openapi"),
    path("api/jobs/", include("jobs.api_urls")),
    path("", include("core.urls")),
    path("dashboards/", include("dashboards.urls")),
    path("jobs/", include("jobs.urls")),
    path("", include("recordings.urls")),
    path("", include("studies.urls")),
    path(
        "accounts/login/",
        auth_views.LoginView.as_view(template_name="accounts/login.html"),
        name="login",
    ),
    path("accounts/logout/", auth_views.LogoutView.as_view(), name="logout"),
    path("admin/", admin.site.urls),
]

# A database that cannot answer (locked, restarting) is a 503 + Retry-After, not a 500.
handler500 = "core.db_busy.server_error"
