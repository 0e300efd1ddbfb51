"""Algorithm 1 as a scikit-learn classifier: correctness, conventions, scale-freedom."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.covariance import ledoit_wolf
from sklearn.linear_model import ElasticNet, Ridge
from sklearn.metrics import roc_auc_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from eeg.decoding import (
    DecoderSettings,
    ErrPDecoder,
    LogisticOnFeatures,
    ThresholdedRegressor,
    _best_threshold,
    authors_pipeline,
    lwf_covariance,
    moabb_pipeline,
)
from eeg.evaluation import cross_validate


@parametrize_with_checks(
    [
        ThresholdedRegressor(),
        ThresholdedRegressor(Ridge(), class_weight=None),
        LogisticOnFeatures(),
        LogisticOnFeatures(C=0.1, class_weight=None),
    ]
)
def test_sklearn_estimator_checks(estimator, check):
    """The 2-D part we wrote ourselves passes every scikit-learn estimator check."""
    check(estimator)


def test_lwf_matches_sklearn():
    X = np.random.default_rng(0).standard_normal((5, 7, 60)) * 1e-5
    C = lwf_covariance(X)
    for i in range(5):
        np.testing.assert_allclose(C[i], ledoit_wolf(X[i].T)[0], rtol=1e-10, atol=1e-25)
    np.testing.assert_allclose(lwf_covariance(X[0]), C[0])


def test_best_threshold_maximises_weighted_accuracy():
    scores = np.array([0.1, 0.2, 0.3, 0.4, 0.9])
    y = np.array([0, 0, 1, 0, 1])
    w = np.ones(5)
    t = _best_threshold(scores, y, w)
    acc = ((scores > t) == y).mean()
    best = max(((scores > c) == y).mean() for c in np.concatenate([[-1], scores]))
    assert acc == best
    # weighting the positives moves the threshold down
    t2 = _best_threshold(scores, y, np.where(y == 1, 10.0, 1.0))
    assert t2 <= t


def test_params_clone_and_settings():
    d = ErrPDecoder(nfilter=2, alpha=1e-3)
    c = clone(d)
    assert c.get_params() == d.get_params()
    assert d.get_settings() == DecoderSettings(nfilter=2, alpha=1e-3)
    assert (
        DecoderSettings.from_dict(d.get_settings().to_dict()).make().get_params() == d.get_params()
    )
    with pytest.raises(ValueError, match="unknown decoder setting"):
        DecoderSettings.from_dict({"nfiltre": 3})


def test_decodes_simulated_session(sessions):
    ep = sessions["S01"]["maze"]
    r = cross_validate(ep.X, ep.y, n_splits=5, seed=0)
    assert 0.7 < r["auc"] < 0.995
    assert 0.3 < r["sensitivity"] <= 1 and 0.3 < r["specificity"] <= 1


def test_shuffled_labels_give_chance(sessions):
    ep = sessions["S02"]["catch"]
    aucs = [
        cross_validate(ep.X, np.random.default_rng(k).permutation(ep.y), n_splits=5, seed=k)["auc"]
        for k in range(3)
    ]
    assert 0.38 < np.mean(aucs) < 0.62


def test_scale_free(sessions):
    """Volt-scale and µV-scale epochs give the same decisions (the L1 step)."""
    ep = sessions["S01"]["catch"]
    a = ErrPDecoder().fit(ep.X, ep.y)
    b = ErrPDecoder().fit(ep.X * 1e6, ep.y)
    np.testing.assert_allclose(
        a.decision_function(ep.X), b.decision_function(ep.X * 1e6), rtol=1e-6, atol=1e-9
    )
    assert (a.predict(ep.X) == b.predict(ep.X * 1e6)).all()


def test_predict_proba_and_labels(sessions):
    ep = sessions["S01"]["maze"]
    m = ErrPDecoder().fit(ep.X, ep.y)
    d, p = m.decision_function(ep.X[:20]), m.predict_proba(ep.X[:20])
    assert p.shape == (20, 2) and np.allclose(p.sum(1), 1)
    assert np.all(np.diff(p[np.argsort(d), 1]) >= -1e-12)  # monotone in the decision
    assert set(m.predict(ep.X)) <= {0, 1}
    # any two labels work (MOABB style), the positive class is classes_[1]
    ys = np.where(ep.y == 1, "Target", "NonTarget")
    ms = ErrPDecoder().fit(ep.X, ys)
    assert list(ms.classes_) == ["NonTarget", "Target"]
    np.testing.assert_allclose(ms.decision_function(ep.X), m.decision_function(ep.X))


def test_fast_decision_equals_pipeline(sessions):
    ep = sessions["S01"]["catch"]
    m = ErrPDecoder().fit(ep.X, ep.y)
    np.testing.assert_allclose(
        m.decision_function(ep.X), m.pipeline_.decision_function(ep.X), rtol=1e-10, atol=1e-12
    )
    np.testing.assert_allclose(m.predict_proba(ep.X), m.pipeline_.predict_proba(ep.X), rtol=1e-10)


def test_same_data_same_model(sessions):
    ep = sessions["S02"]["maze"]
    a = ErrPDecoder().fit(ep.X, ep.y).decision_function(ep.X)
    b = ErrPDecoder().fit(ep.X, ep.y).decision_function(ep.X)
    np.testing.assert_array_equal(a, b)


def test_input_validation(sessions):
    ep = sessions["S01"]["maze"]
    with pytest.raises(ValueError, match="n_epochs, n_channels, n_times"):
        ErrPDecoder().fit(ep.X[:, 0], ep.y)
    with pytest.raises(ValueError, match="exactly 2 classes"):
        ErrPDecoder().fit(ep.X, np.zeros(len(ep.y)))
    bad = ep.X.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ErrPDecoder().fit(bad, ep.y)
    m = ErrPDecoder().fit(ep.X, ep.y)
    with pytest.raises(ValueError, match="fitted on 16 x 101"):
        m.decision_function(ep.X[:, :8])
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        ErrPDecoder().predict(ep.X)


def test_comparison_pipelines_run(sessions):
    ep = sessions["S01"]["catch"]
    tr, te = np.arange(len(ep)) % 3 != 0, np.arange(len(ep)) % 3 == 0
    for pipe in (authors_pipeline(), moabb_pipeline()):
        pipe.fit(ep.X[tr], ep.y[tr])
        assert roc_auc_score(ep.y[te], pipe.decision_function(ep.X[te])) > 0.6


def test_thresholded_regressor_with_elasticnet_on_l1_features():
    """Steps 5-6 alone on separable 2-D data."""
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(0, 1, (80, 5)), rng.normal(1.5, 1, (20, 5))])
    y = np.r_[np.zeros(80), np.ones(20)].astype(int)
    m = ThresholdedRegressor(ElasticNet(alpha=1e-3)).fit(X, y)
    bal = 0.5 * ((m.predict(X)[y == 1] == 1).mean() + (m.predict(X)[y == 0] == 0).mean())
    assert bal > 0.85


# --------------------------------------------------------------------------- classifier "lr"
def test_logistic_on_features_is_standardised_logistic_regression():
    """The folded decision equals StandardScaler + LogisticRegression, at any feature scale."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    rng = np.random.default_rng(1)
    X = np.vstack([rng.normal(0, 1, (90, 6)), rng.normal(0.8, 1, (30, 6))]) * 1e-12
    y = np.r_[np.zeros(90), np.ones(30)].astype(int)
    m = LogisticOnFeatures(C=0.5).fit(X, y)
    ref = make_pipeline(
        StandardScaler(), LogisticRegression(C=0.5, class_weight="balanced", max_iter=1000)
    ).fit(X, y)
    np.testing.assert_allclose(m.decision_function(X), ref.decision_function(X), rtol=1e-6)
    np.testing.assert_allclose(m.predict_proba(X), ref.predict_proba(X), rtol=1e-6)
    assert m.threshold_ == 0.0 and m.platt_ == 1.0


def test_lr_classifier_decodes_and_chooses_C(sessions):
    ep = sessions["S01"]["maze"]
    d = ErrPDecoder(classifier="lr")
    r = cross_validate(ep.X, ep.y, n_splits=4, seed=0, decoder=d)
    assert 0.7 < r["auc"] < 0.995
    m = ErrPDecoder(classifier="lr", C_grid=(0.01, 1.0)).fit(ep.X, ep.y)
    assert m.C_ in (0.01, 1.0) and set(m.C_scores_) == {"0.01", "1.0"} and m.alpha_ is None
    np.testing.assert_allclose(
        m.decision_function(ep.X), m.pipeline_.decision_function(ep.X), rtol=1e-9, atol=1e-12
    )
    fixed = ErrPDecoder(classifier="lr", C=0.3, C_grid=()).fit(ep.X, ep.y)
    assert fixed.C_ == 0.3 and fixed.C_scores_ == {}
    again = ErrPDecoder(classifier="lr", C=0.3, C_grid=()).fit(ep.X, ep.y)
    np.testing.assert_array_equal(fixed.decision_function(ep.X), again.decision_function(ep.X))
    paper = ErrPDecoder().fit(ep.X, ep.y)
    assert paper.C_ is None and paper.alpha_ in DecoderSettings().alpha_grid


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"classifier": "svm"}, "classifier must be one of paper, lr"),
        ({"nfilter": 0}, "nfilter must be an integer >= 1"),
        ({"nelec": 1}, "nelec must be an integer >= 2 or None"),
        ({"alpha": 0.0}, "alpha must be a finite number > 0"),
        ({"C": float("inf")}, "C must be a finite number > 0"),
        ({"C_grid": (1.0, -1.0)}, "C_grid values must be finite and > 0"),
        ({"l1_ratio": 2.0}, r"l1_ratio must be in \[0, 1\]"),
        ({"class_weight": "equal"}, "class_weight must be"),
    ],
)
def test_settings_are_validated_naming_the_setting(kw, message, sessions):
    with pytest.raises(ValueError, match=message):
        DecoderSettings(**kw)
    ep = sessions["S01"]["maze"]
    with pytest.raises(ValueError, match=message):  # the estimator too, at fit (sklearn style)
        ErrPDecoder(**kw).fit(ep.X, ep.y)


def test_settings_round_trip_with_classifier():
    s = DecoderSettings(classifier="lr", C=2.0, C_grid=(0.5, 5.0), nfilter=2, nelec=None)
    assert DecoderSettings.from_dict(s.to_dict()) == s
    assert s.make().get_settings() == s
