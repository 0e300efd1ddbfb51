"""Every job setting is bounded: the tables that bound the RL settings cover every integer
field of ``rl.settings.Settings`` (a field added there without a bound fails here), and
what the start form offers as examples stays within the bounds."""

from __future__ import annotations

import pytest

from jobs.kinds import KINDS, SettingsError, validate_settings
from jobs.kinds.fields import check_shape, int_fields
from jobs.kinds.rl import RL_BOUNDS

pytestmark = pytest.mark.django_db


def test_every_integer_field_of_the_rl_settings_has_a_platform_bound():
    from rl.settings import Settings

    missing = [name for name in int_fields(Settings) if name not in RL_BOUNDS]
    assert missing == []
    assert "bdqn.hidden" in int_fields(Settings) and "seeds" in int_fields(Settings)


def test_the_examples_of_every_kind_are_within_the_bounds():
    for kind in KINDS.values():
        if kind.is_part or kind.on_sessions:
            continue  # parts have no form; session kinds need stored recordings
        validate_settings(kind.name, kind.example())


@pytest.mark.parametrize(
    "value",
    ["/etc/passwd", "..", "~admin", "file:secret", "https:example.org", "a\\b", "x\x00y"],
)
def test_no_text_that_names_a_file_folder_or_url_passes(value):
    with pytest.raises(SettingsError, match="never names a file") as refused:
        check_shape({"experiments": [{"name": value}]})
    assert refused.value.field == "settings.experiments[0].name"


@pytest.mark.parametrize("value", ["S01", "c12-S01", "robust_20", "#..G#", "run 3: beta=0.5"])
def test_names_kinds_and_layouts_pass(value):
    check_shape({"experiments": [{"name": value}]})
