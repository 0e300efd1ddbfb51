"""URLs of the manual-labelling study (participant pages, participant API, staff pages)."""

app_name = "studies"
urlpatterns: list = []
