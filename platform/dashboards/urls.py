from django.urls import path

from dashboards import views

app_name = "dashboards"
urlpatterns = [
    path("", views.index, name="index"),
    path("decoding/", views.decoding, name="decoding"),
    path("rl/", views.rl, name="rl"),
    path("subjectivity/", views.subjectivity, name="subjectivity"),
    path("tables/<slug:table>.csv", views.table_csv, name="table-csv"),
]
