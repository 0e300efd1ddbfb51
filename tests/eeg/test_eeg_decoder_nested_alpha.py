"""The decoder chooses its elastic-net strength by cross-validation inside the training
epochs (nested CV when the decoder is itself cross-validated), from a grid fixed in
:class:`eeg.decoding.DecoderSettings`; a fixed ``alpha`` stays available."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import StratifiedKFold

from eeg.decoding import DecoderSettings, ErrPDecoder, ThresholdedRegressor


def test_the_default_chooses_alpha_from_the_preregistered_grid(sessions):
    ep = sessions["S01"]["maze"]
    model = ErrPDecoder().fit(ep.X, ep.y)
    assert DecoderSettings().alpha_grid == (1e-4, 1e-3, 1e-2)
    assert model.alpha_ in DecoderSettings().alpha_grid
    assert set(model.alpha_scores_) == {"0.0001", "0.001", "0.01"}
    best = max(model.alpha_scores_.values())
    assert model.alpha_scores_[repr(model.alpha_)] == best
    assert model.pipeline_[-1].regressor_.alpha == model.alpha_  # the final fit uses it


def test_the_inner_scores_are_auc_on_held_out_inner_folds(sessions):
    """Recomputed here from the pipeline's own feature steps, fold by fold."""
    ep = sessions["S02"]["maze"]
    model = ErrPDecoder().fit(ep.X, ep.y)
    from sklearn.linear_model import ElasticNet

    scores = {a: [] for a in model.alpha_grid}
    for train, test in StratifiedKFold(3).split(ep.X, ep.y):
        features = ErrPDecoder()._build(ep.X.shape[1])[:-1]
        f_train = features.fit_transform(ep.X[train], ep.y[train])
        f_test = features.transform(ep.X[test])
        for a in model.alpha_grid:
            clf = ThresholdedRegressor(ElasticNet(alpha=a, l1_ratio=0.5)).fit(f_train, ep.y[train])
            scores[a].append(roc_auc_score(ep.y[test], clf.regressor_.predict(f_test)))
    for a, values in scores.items():
        assert model.alpha_scores_[repr(a)] == pytest.approx(np.mean(values), abs=1e-12)


def test_an_empty_grid_keeps_alpha_fixed(sessions):
    ep = sessions["S01"]["catch"]
    model = ErrPDecoder(alpha=1e-3, alpha_grid=()).fit(ep.X, ep.y)
    assert model.alpha_ == 1e-3 and model.alpha_scores_ == {}
    assert model.pipeline_[-1].regressor_.alpha == 1e-3


def test_too_few_epochs_of_a_class_for_the_inner_folds_falls_back_to_alpha(sessions):
    ep = sessions["S01"]["maze"]
    errors = np.flatnonzero(ep.y == 1)[:2]
    keep = np.concatenate([np.flatnonzero(ep.y == 0)[:30], errors])
    model = ErrPDecoder(alpha=1e-4).fit(ep.X[keep], ep.y[keep])
    assert model.alpha_ == 1e-4 and model.alpha_scores_ == {}


def test_same_data_same_choice(sessions):
    ep = sessions["S02"]["catch"]
    a, b = ErrPDecoder().fit(ep.X, ep.y), ErrPDecoder().fit(ep.X, ep.y)
    assert a.alpha_ == b.alpha_ and a.alpha_scores_ == b.alpha_scores_
    np.testing.assert_array_equal(a.decision_function(ep.X), b.decision_function(ep.X))


def test_settings_round_trip_through_json_and_refuse_bad_grids():
    import json

    settings = DecoderSettings(alpha_grid=(1e-3, 1e-2), inner_folds=4)
    assert DecoderSettings.from_dict(json.loads(json.dumps(settings.to_dict()))) == settings
    for bad in ({"alpha_grid": [0.0]}, {"alpha_grid": [-1e-3]}, {"inner_folds": 1}):
        with pytest.raises(ValueError, match="alpha_grid|inner_folds"):
            DecoderSettings.from_dict(bad)
