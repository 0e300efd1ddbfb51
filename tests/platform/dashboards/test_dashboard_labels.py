"""The dashboards' one label table: settings and columns in words, whatever the keys."""

from dashboards.labels import flat_settings, label, setting_text, settings_rows


def test_known_unknown_and_nested_keys_are_labelled():
    assert label("n_splits") == "cross-validation folds"
    assert label("some_new_setting") == "some new setting"  # never dropped, never raw
    assert label("experiments[2].feedback.kind") == "experiment 3 · feedback · kind"


def test_settings_flatten_by_path_and_read_as_words():
    flat = flat_settings({"experiments": [{"method": "robust", "feedback": {"kind": "x"}}],
                          "band": [0.5, 40.0]})  # fmt: skip
    assert flat == {
        "band": [0.5, 40.0],
        "experiments[0].feedback.kind": "x",
        "experiments[0].method": "robust",
    }
    assert setting_text([0.5, 40.0], "band") == "0.5 – 40"
    assert setting_text(None, "channels") == "every EEG channel"
    assert setting_text(None, "other") == "none" and setting_text(True) == "yes"
    assert setting_text([0.1, 1.0, 10.0], "C_grid") == "0.1, 1.0, 10.0"  # not a range
    rows = settings_rows({"seed": 0, "recordings": [3, 4], "n_splits": 5})
    assert [r["label"] for r in rows] == ["sessions", "cross-validation folds", "seed"]
    assert rows[0]["value"] == "3, 4"
