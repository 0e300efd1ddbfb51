"""Recording.stored_bytes: what each recording occupies in storage (the storage quotas sum
it); rows stored before count their original's size."""

from django.db import migrations, models
from django.db.models import F


def count_existing(apps, schema_editor):
    Recording = apps.get_model("recordings", "Recording")
    Recording.objects.filter(stored_bytes=0).update(stored_bytes=F("size_bytes"))


class Migration(migrations.Migration):
    dependencies = [("recordings", "0001_initial")]

    operations = [
        migrations.AddField(
            model_name="recording",
            name="stored_bytes",
            field=models.BigIntegerField(
                default=0,
                help_text="bytes this recording occupies in storage (original + FIF copy)",
            ),
        ),
        migrations.RunPython(count_existing, migrations.RunPython.noop),
    ]
