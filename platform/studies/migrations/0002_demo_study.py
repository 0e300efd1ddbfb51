"""The ready demo study at /study/demo/ (created once; staff may edit or deactivate it)."""

from django.db import migrations


def create_demo(apps, schema_editor):
    from studies.demo import ensure_demo

    ensure_demo(apps.get_model("studies", "Study"))


class Migration(migrations.Migration):
    dependencies = [("studies", "0001_initial")]
    operations = [migrations.RunPython(create_demo, migrations.RunPython.noop)]
