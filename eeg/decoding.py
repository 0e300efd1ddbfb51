"""The paper's Riemannian ErrP decoder (Algorithm 1) as a scikit-learn classifier.

Algorithm 1 ("Riemannian Geometry based ErrP classification"), on preprocessed epochs
(:mod:`eeg.preprocessing`: band-pass 0.5-40 Hz, 0-0.8 s, 0.2 s baseline):

1. xDAWN spatial filtering with special-form covariances:
   :class:`pyriemann.estimation.XdawnCovariances` (``nfilter`` filters per class; each
   epoch's covariance is computed on ``[prototypes; filtered epoch]``);
2. electrode (virtual channel) selection by backward elimination:
   :class:`pyriemann.channelselection.ElectrodeSelection` (``nelec``, metric ``"riemann"``);
3. tangent-space projection: :class:`pyriemann.tangentspace.TangentSpace`
   (metric ``"logeuclid"``);
4. L1 normalisation of the feature vector (:class:`sklearn.preprocessing.Normalizer`);
5. regularised regression: :class:`sklearn.linear_model.ElasticNet` on the 0/1 labels;
6. a decision threshold on the regression output chosen by maximising the (class-weighted)
   accuracy on the training set.

Why step 4 matters: pyRiemann's log-Euclidean tangent vectors scale with the covariance, so
volt-scale epochs give features of about 1e-12 and a regularised regression then predicts a
constant. L1 normalisation makes the pipeline scale-free (scaling ``X`` by 1e6 gives the
same predictions; tested).

Class imbalance (the protocol has 20 % errors): with ``class_weight="balanced"`` (default)
the regression is fitted with balanced sample weights and the threshold maximises the
weighted accuracy, i.e. the balanced accuracy. ``class_weight=None`` reproduces the paper's
plain accuracy.

:class:`ThresholdedRegressor` (steps 5-6) is a generic 2-D scikit-learn classifier and
passes scikit-learn's estimator checks; :class:`ErrPDecoder` chains steps 1-6 on 3-D epochs.
Settings live in :class:`DecoderSettings`.

Classifier (``classifier``): ``"paper"`` is steps 5-6 above; ``"lr"`` replaces them with a
logistic regression on the same (L1-normalised) tangent-space features, standardised first
(:class:`LogisticOnFeatures`, strength ``C`` chosen from ``C_grid`` by the same inner CV).

Comparison pipelines on the same data: :func:`authors_pipeline` (the authors' published
pipeline: xDAWN covariances 4 filters 'lwf' -> electrode selection 8 -> tangent space ->
L1 -> elastic net) and :func:`moabb_pipeline` (MOABB's xDAWN covariances + tangent space +
logistic regression).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = [
    "DecoderSettings",
    "CLASSIFIERS",
    "ErrPDecoder",
    "LogisticOnFeatures",
    "ThresholdedRegressor",
    "authors_pipeline",
    "lwf_covariance",
    "moabb_pipeline",
]


@dataclass(frozen=True)
class DecoderSettings:
    """Every setting of :class:`ErrPDecoder` (Algorithm 1), with the defaults we use.

    Attributes
    ----------
    nfilter : int
        xDAWN filters per class (``XdawnCovariances(nfilter)``); with two classes the
        special-form covariance is ``4 * nfilter`` square.
    xdawn_estimator : str
        Covariance estimator inside xDAWN (pyRiemann name).
    cov_estimator : str
        Covariance estimator of each epoch: ``"lwf"`` (Ledoit-Wolf shrinkage, computed by
        :func:`lwf_covariance`, numerically the same as pyRiemann's ``"lwf"`` but
        vectorised), or any pyRiemann estimator name (``"oas"``, ``"scm"``, ...).
    nelec : int
        Virtual channels kept by ``ElectrodeSelection(nelec, metric="riemann")``; no
        selection when it is at least the covariance size.
    ts_metric : str
        ``TangentSpace(metric=...)`` (paper: ``"logeuclid"``).
    alpha : float
        ElasticNet regularisation strength, relative to L1-normalised features: the strength
        used when :attr:`alpha_grid` is empty, or when a class has fewer training epochs
        than :attr:`inner_folds`.
    alpha_grid : tuple of float
        Candidate strengths, chosen among at every ``fit`` by an inner cross-validation on
        the training epochs (so a cross-validated decoder is nested CV): :attr:`inner_folds`
        contiguous stratified folds, mean AUC of the held-out folds, ties to the larger
        strength. Pre-registered (17 Dec 2026, before measuring it): the old fixed 1e-4, the
        1e-3 that scored higher on independent recordings, and 1e-2. Empty: :attr:`alpha`
        is fixed.
    inner_folds : int
        Folds of that inner cross-validation (>= 2).
    l1_ratio : float
        ElasticNet mix of L1 and L2 penalties.
    class_weight : str or None
        ``"balanced"``: balanced sample weights in the regression and a threshold that
        maximises balanced accuracy; ``None``: unweighted, plain accuracy (the paper).
    classifier : str
        ``"paper"``: Algorithm 1's elastic net and threshold (steps 5-6); ``"lr"``: logistic
        regression on the standardised features (:class:`LogisticOnFeatures`).
    C : float
        Inverse regularisation strength of ``"lr"`` (scikit-learn's ``C``) when
        :attr:`C_grid` is empty or a class is too small for the inner folds.
    C_grid : tuple of float
        Candidate ``C`` of ``"lr"``, chosen by the same inner CV as :attr:`alpha_grid`
        (ties to the smaller ``C``, the stronger penalty). Not tuned on any data: a decade
        either side of scikit-learn's default 1. Empty: :attr:`C` is fixed.
    """

    nfilter: int = 4
    xdawn_estimator: str = "scm"
    cov_estimator: str = "lwf"
    nelec: int = 8
    ts_metric: str = "logeuclid"
    alpha: float = 1e-4
    l1_ratio: float = 0.5
    class_weight: str | None = "balanced"
    alpha_grid: tuple[float, ...] = (1e-4, 1e-3, 1e-2)
    inner_folds: int = 3
    classifier: str = "paper"
    C: float = 1.0
    C_grid: tuple[float, ...] = (0.1, 1.0, 10.0)

    def __post_init__(self) -> None:
        check_decoder_params(self)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["alpha_grid"] = list(self.alpha_grid)
        data["C_grid"] = list(self.C_grid)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> DecoderSettings:
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown decoder setting(s): {', '.join(sorted(unknown))}")
        data = dict(data)
        for name in ("alpha_grid", "C_grid"):
            if name in data:
                grid = data[name]
                if not isinstance(grid, (list, tuple)):
                    raise ValueError(f"{name} must be a list of numbers, got {grid!r}")
                data[name] = tuple(grid)
        return cls(**data)

    def make(self) -> ErrPDecoder:
        """A new unfitted :class:`ErrPDecoder` with these settings."""
        return ErrPDecoder(**asdict(self))


CLASSIFIERS = ("paper", "lr")
"""The classifiers of :attr:`DecoderSettings.classifier`."""


def _check_grid(grid, name: str) -> None:
    values = tuple(grid or ())
    if not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in values):
        raise ValueError(f"{name} must hold numbers, got {values!r}")
    if any(not (a > 0 and np.isfinite(a)) for a in values):
        raise ValueError(f"{name} values must be finite and > 0, got {values!r}")


def _check_alpha_grid(grid, inner_folds) -> None:
    _check_grid(grid, "alpha_grid")
    if isinstance(inner_folds, bool) or not isinstance(inner_folds, int) or inner_folds < 2:
        raise ValueError(f"inner_folds must be an integer >= 2, got {inner_folds!r}")


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def check_decoder_params(p) -> None:
    """Validate the settings of a :class:`DecoderSettings` / :class:`ErrPDecoder`
    (anything with their attributes); ValueError naming the setting."""
    _check_alpha_grid(p.alpha_grid, p.inner_folds)
    _check_grid(p.C_grid, "C_grid")
    if p.classifier not in CLASSIFIERS:
        raise ValueError(
            f"classifier must be one of {', '.join(CLASSIFIERS)}, got {p.classifier!r}"
        )
    if not _is_int(p.nfilter) or p.nfilter < 1:
        raise ValueError(f"nfilter must be an integer >= 1, got {p.nfilter!r}")
    if p.nelec is not None and (not _is_int(p.nelec) or p.nelec < 2):
        raise ValueError(f"nelec must be an integer >= 2 or None, got {p.nelec!r}")
    for name in ("alpha", "C"):
        v = getattr(p, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and np.isfinite(v)):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if (
        isinstance(p.l1_ratio, bool)
        or not isinstance(p.l1_ratio, (int, float))
        or not 0 <= p.l1_ratio <= 1
    ):
        raise ValueError(f"l1_ratio must be in [0, 1], got {p.l1_ratio!r}")
    if p.class_weight not in ("balanced", None) and not isinstance(p.class_weight, dict):
        raise ValueError(f"class_weight must be 'balanced', a dict or None, got {p.class_weight!r}")


_DEFAULT = DecoderSettings()


# --------------------------------------------------------------------------- covariance
def lwf_covariance(X: np.ndarray) -> np.ndarray:
    """Ledoit-Wolf shrunk covariance of multichannel signals, vectorised.

    The same estimate as :func:`sklearn.covariance.ledoit_wolf` on ``X.T`` (what pyRiemann's
    ``"lwf"`` calls once per matrix), for any number of leading dimensions.

    Parameters
    ----------
    X : ndarray, shape (..., n_channels, n_times)

    Returns
    -------
    C : ndarray, shape (..., n_channels, n_channels)
    """
    X = np.asarray(X, dtype=float)
    X = X - X.mean(axis=-1, keepdims=True)
    p, n = X.shape[-2], X.shape[-1]
    emp = X @ np.swapaxes(X, -1, -2) / n
    if p == 1:
        return emp
    X2 = X**2
    trace = np.trace(emp, axis1=-2, axis2=-1)
    mu = trace / p
    beta_ = (X2 @ np.swapaxes(X2, -1, -2)).sum(axis=(-2, -1))
    delta_ = (emp**2).sum(axis=(-2, -1))
    beta = (beta_ / n - delta_) / (p * n)
    delta = (delta_ - 2.0 * mu * trace + p * mu**2) / p
    beta = np.minimum(beta, delta)
    shrinkage = np.where(beta == 0, 0.0, beta / np.where(delta == 0, 1.0, delta))
    eye = np.eye(p)
    return (1.0 - shrinkage)[..., None, None] * emp + (shrinkage * mu)[..., None, None] * eye


def _cov_estimator(name: str):
    return lwf_covariance if name == "lwf" else name


# --------------------------------------------------------------------------- classifier
def _best_threshold(scores: np.ndarray, y01: np.ndarray, w: np.ndarray) -> float:
    """Threshold on ``scores`` maximising the weighted accuracy (``score > t`` is class 1)."""
    keep = w > 0  # zero-weight samples must not move the cut (weights = repetitions)
    scores, y01, w = scores[keep], y01[keep], w[keep]
    order = np.argsort(scores, kind="stable")
    s, yy, ww = scores[order], y01[order], w[order]
    # candidate k: everything up to index k-1 predicted 0, from k on predicted 1
    pos_w = np.concatenate([[0.0], np.cumsum(ww * yy)])  # weight of 1s among the first k
    neg_w = np.concatenate([[0.0], np.cumsum(ww * (1 - yy))])
    correct = neg_w + (pos_w[-1] - pos_w)  # 0s below + 1s from k on
    # only cut between distinct scores
    distinct = np.concatenate([[True], s[1:] > s[:-1], [True]])
    correct = np.where(distinct, correct, -np.inf)
    best = np.flatnonzero(correct == correct.max())
    k = int(best[len(best) // 2])
    if k == 0:
        return float(s[0] - 1.0)
    if k == len(s):
        return float(s[-1])
    return float((s[k - 1] + s[k]) / 2.0)


class ThresholdedRegressor(ClassifierMixin, BaseEstimator):
    """Binary classifier from a regressor on 0/1 targets plus a training-set threshold.

    Steps 5-6 of Algorithm 1: fit ``regressor`` to the labels coded 0 (``classes_[0]``) and 1
    (``classes_[1]``), then choose the threshold on its output that maximises the
    (class-weighted) training accuracy.

    Parameters
    ----------
    regressor : estimator or None
        A scikit-learn regressor (default ``ElasticNet(alpha=1e-4, l1_ratio=0.5)``).
    class_weight : "balanced", dict or None
        Weights of the classes in the regression and the threshold objective: balanced
        (inverse class frequency), ``{label: weight}``, or none.

    Attributes
    ----------
    classes_ : ndarray, shape (2,)
    regressor_ : estimator
        The fitted regressor.
    threshold_ : float
        On the regressor's output.
    platt_ : float
        Slope ``a`` of ``predict_proba = sigmoid(a * decision)``, a logistic fit on the
        training decisions with the fit's sample and class weights and no intercept, so that
        ``p > 0.5`` exactly when ``predict`` says ``classes_[1]`` (with balanced class
        weights the probabilities assume equal priors; fitted on the training data, so
        optimistic).
    n_features_in_ : int
    """

    def __init__(self, regressor=None, class_weight="balanced"):
        self.regressor = regressor
        self.class_weight = class_weight

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.classifier_tags.multi_class = False
        return tags

    def fit(self, X, y, sample_weight=None):
        """Fit the regressor and choose the threshold.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
        y : array-like, shape (n_samples,)
            Two classes.
        sample_weight : array-like, shape (n_samples,) or None
            Multiplied with the class weights.
        """
        from sklearn.linear_model import ElasticNet, LogisticRegression

        X, y = validate_data(self, X, y, reset=True)
        check_classification_targets(y)
        self.classes_, y01 = np.unique(y, return_inverse=True)
        if len(self.classes_) != 2:
            raise ValueError(
                f"Only binary classification is supported. ThresholdedRegressor got "
                f"{len(self.classes_)} class(es)."
            )
        w = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, dtype=float)
        if w.shape != (len(y),):
            raise ValueError(f"sample_weight must have shape ({len(y)},), got {w.shape}")
        cw = self.class_weight
        if cw == "balanced":
            counts = np.bincount(y01, weights=w, minlength=2)
            w = w * (w.sum() / (2.0 * np.maximum(counts, 1e-300)))[y01]
        elif isinstance(cw, dict):
            w = w * np.array([float(cw.get(c, 1.0)) for c in self.classes_])[y01]
        elif cw is not None:
            raise ValueError(f"class_weight must be 'balanced', a dict or None, got {cw!r}")
        reg = ElasticNet(alpha=1e-4, l1_ratio=0.5) if self.regressor is None else self.regressor
        self.regressor_ = clone(reg).fit(X, y01.astype(float), sample_weight=w)
        scores = self.regressor_.predict(X)
        self.threshold_ = _best_threshold(scores, y01, w)
        dec = scores - self.threshold_
        spread = float(np.sqrt(np.average(dec**2, weights=w))) if w.sum() > 0 else 0.0
        a = 1.0
        if spread > 0:
            lr = LogisticRegression(C=1.0, fit_intercept=False)
            lr.fit((dec / spread)[:, None], y01, sample_weight=w)
            a = max(float(lr.coef_[0, 0]), 1e-3) / spread
        self.platt_ = float(a)
        return self

    def decision_function(self, X):
        """Regression output minus threshold, shape (n_samples,); > 0 means ``classes_[1]``."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        return self.regressor_.predict(X) - self.threshold_

    def predict(self, X):
        """Class labels, shape (n_samples,)."""
        d = self.decision_function(X)
        return self.classes_[(d > 0).astype(int)]

    def predict_proba(self, X):
        """Platt-scaled probabilities, shape (n_samples, 2) (columns follow ``classes_``)."""
        check_is_fitted(self)
        p1 = 1.0 / (1.0 + np.exp(-self.platt_ * self.decision_function(X)))
        return np.column_stack([1.0 - p1, p1])


class LogisticOnFeatures(ClassifierMixin, BaseEstimator):
    """Logistic regression on standardised features, exposed as one linear decision.

    The ``"lr"`` classifier of :class:`ErrPDecoder`: features are standardised (mean 0,
    variance 1 on the training set: tangent-space features of volt-scale epochs are tiny),
    then :class:`sklearn.linear_model.LogisticRegression` (L2, ``C``, ``class_weight``).
    The standardisation is folded into the coefficients, so that, as for
    :class:`ThresholdedRegressor`, ``decision_function(X) = X @ regressor_.coef_ +
    regressor_.intercept_ - threshold_`` with ``threshold_ = 0`` and ``predict_proba =
    sigmoid(platt_ * decision)`` with ``platt_ = 1`` (the logistic model's own
    probabilities).

    Parameters
    ----------
    C : float
        Inverse regularisation strength.
    class_weight : "balanced", dict or None

    Attributes
    ----------
    classes_ : ndarray, shape (2,)
    regressor_ : sklearn.linear_model.LinearRegression
        The folded linear decision (``coef_`` shape (n_features,), ``intercept_`` float).
    threshold_ : float
        0.
    platt_ : float
        1.
    n_features_in_ : int
    """

    def __init__(self, C=1.0, class_weight="balanced"):
        self.C = C
        self.class_weight = class_weight

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.classifier_tags.multi_class = False
        return tags

    def fit(self, X, y, sample_weight=None):
        """Standardise, fit the logistic regression, fold the scaling in.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
        y : array-like, shape (n_samples,)
            Two classes.
        sample_weight : array-like, shape (n_samples,) or None
        """
        from sklearn.linear_model import LinearRegression, LogisticRegression

        X, y = validate_data(self, X, y, reset=True)
        check_classification_targets(y)
        self.classes_, y01 = np.unique(y, return_inverse=True)
        if len(self.classes_) != 2:
            raise ValueError(
                f"Only binary classification is supported. LogisticOnFeatures got "
                f"{len(self.classes_)} class(es)."
            )
        cw = self.class_weight
        if isinstance(cw, dict):
            cw = {i: float(cw.get(c, 1.0)) for i, c in enumerate(self.classes_)}
        elif cw not in ("balanced", None):
            raise ValueError(f"class_weight must be 'balanced', a dict or None, got {cw!r}")
        w = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, dtype=float)
        if w.shape != (len(y),):
            raise ValueError(f"sample_weight must have shape ({len(y)},), got {w.shape}")
        if not w.sum() > 0:
            raise ValueError("sample_weight: the weights are all zero (need a positive sum)")
        mean = np.average(X, axis=0, weights=w)
        scale = np.sqrt(np.average((X - mean) ** 2, axis=0, weights=w))
        scale = np.where(scale > 1e-12 * max(float(np.abs(X).max()), 1e-300), scale, 1.0)
        lr = LogisticRegression(C=float(self.C), class_weight=cw, max_iter=1000)
        lr.fit((X - mean) / scale, y01, sample_weight=sample_weight)
        coef = lr.coef_[0] / scale
        reg = LinearRegression()
        reg.coef_ = coef
        reg.intercept_ = float(lr.intercept_[0] - coef @ mean)
        reg.n_features_in_ = X.shape[1]
        self.regressor_ = reg
        self.threshold_ = 0.0
        self.platt_ = 1.0
        return self

    def decision_function(self, X):
        """Log-odds of ``classes_[1]``, shape (n_samples,)."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        return X @ self.regressor_.coef_ + self.regressor_.intercept_ - self.threshold_

    def predict(self, X):
        """Class labels, shape (n_samples,)."""
        d = self.decision_function(X)
        return self.classes_[(d > 0).astype(int)]

    def predict_proba(self, X):
        """Probabilities, shape (n_samples, 2) (columns follow ``classes_``)."""
        d = self.decision_function(X)
        p1 = 1.0 / (1.0 + np.exp(-self.platt_ * d))
        return np.column_stack([1.0 - p1, p1])


class ErrPDecoder(ClassifierMixin, BaseEstimator):
    """Algorithm 1 of the paper on epochs: xDAWN covariances -> electrode selection ->
    tangent space -> L1 -> elastic net -> accuracy-maximising threshold.

    Parameters
    ----------
    nfilter, xdawn_estimator, cov_estimator, nelec, ts_metric, alpha, l1_ratio, class_weight,
    alpha_grid, inner_folds, classifier, C, C_grid
        See :class:`DecoderSettings` (the defaults are taken from it).

    Attributes
    ----------
    classes_ : ndarray, shape (2,)
        Sorted labels; ``classes_[1]`` is the positive class (1 = error seen).
    pipeline_ : sklearn.pipeline.Pipeline
        The fitted steps.
    threshold_ : float
    n_channels_, n_times_ : int
        Epoch shape seen in ``fit``.
    alpha_ : float or None
        The elastic-net strength of the final fit (chosen from ``alpha_grid``, or ``alpha``);
        None with ``classifier="lr"``.
    alpha_scores_ : dict
        ``repr(alpha) -> mean inner-CV AUC`` of each candidate (empty when none was scored).
    C_ : float or None
        The logistic regression's ``C`` of the final fit (``"lr"``; None with ``"paper"``).
    C_scores_ : dict
        ``repr(C) -> mean inner-CV AUC`` (``"lr"``).

    Notes
    -----
    ``X`` are epochs of shape (n_epochs, n_channels, n_times) in volts (any scale works).
    Labels can be any two values (MOABB's ``"Target"``/``"NonTarget"`` work as they are).
    """

    def __init__(
        self,
        nfilter=_DEFAULT.nfilter,
        xdawn_estimator=_DEFAULT.xdawn_estimator,
        cov_estimator=_DEFAULT.cov_estimator,
        nelec=_DEFAULT.nelec,
        ts_metric=_DEFAULT.ts_metric,
        alpha=_DEFAULT.alpha,
        l1_ratio=_DEFAULT.l1_ratio,
        class_weight=_DEFAULT.class_weight,
        alpha_grid=_DEFAULT.alpha_grid,
        inner_folds=_DEFAULT.inner_folds,
        classifier=_DEFAULT.classifier,
        C=_DEFAULT.C,
        C_grid=_DEFAULT.C_grid,
    ):
        self.nfilter = nfilter
        self.xdawn_estimator = xdawn_estimator
        self.cov_estimator = cov_estimator
        self.nelec = nelec
        self.ts_metric = ts_metric
        self.alpha = alpha
        self.l1_ratio = l1_ratio
        self.class_weight = class_weight
        self.alpha_grid = alpha_grid
        self.inner_folds = inner_folds
        self.classifier = classifier
        self.C = C
        self.C_grid = C_grid

    def get_settings(self) -> DecoderSettings:
        """The parameters as a :class:`DecoderSettings`."""
        params = self.get_params()
        params["alpha_grid"] = tuple(params["alpha_grid"] or ())
        params["C_grid"] = tuple(params["C_grid"] or ())
        return DecoderSettings(**params)

    def _check_X(self, X, *, fitting: bool) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 3:
            raise ValueError(
                f"X must be epochs of shape (n_epochs, n_channels, n_times), got shape {X.shape}"
            )
        if not np.all(np.isfinite(X)):
            raise ValueError("X contains NaN or infinite values")
        if not fitting and (X.shape[1], X.shape[2]) != (self.n_channels_, self.n_times_):
            raise ValueError(
                f"epochs have {X.shape[1]} channels x {X.shape[2]} samples; the decoder was "
                f"fitted on {self.n_channels_} x {self.n_times_}"
            )
        return X

    def _classifier_step(self, value: float | None = None):
        """The last step: ``"paper"``'s thresholded elastic net (strength ``value`` or
        ``alpha``) or ``"lr"``'s logistic regression (``C`` = ``value`` or ``C``)."""
        from sklearn.linear_model import ElasticNet

        if self.classifier == "lr":
            return LogisticOnFeatures(
                C=float(self.C if value is None else value), class_weight=self.class_weight
            )
        return ThresholdedRegressor(
            ElasticNet(
                alpha=float(self.alpha if value is None else value), l1_ratio=float(self.l1_ratio)
            ),
            class_weight=self.class_weight,
        )

    def _build(self, n_channels: int, alpha: float | None = None):
        from pyriemann.channelselection import ElectrodeSelection
        from pyriemann.estimation import XdawnCovariances
        from pyriemann.tangentspace import TangentSpace
        from sklearn.pipeline import Pipeline
        from sklearn.preprocessing import Normalizer

        size = 4 * min(int(self.nfilter), n_channels)  # pyRiemann uses min(nfilter, n_channels)
        steps = [
            (
                "xdawncov",
                XdawnCovariances(
                    nfilter=int(self.nfilter),
                    estimator=_cov_estimator(self.cov_estimator),
                    xdawn_estimator=self.xdawn_estimator,
                ),
            )
        ]
        if self.nelec is not None and int(self.nelec) < size:
            steps.append(("elecsel", ElectrodeSelection(nelec=int(self.nelec), metric="riemann")))
        steps += [
            ("tangent", TangentSpace(metric=self.ts_metric)),
            ("l1", Normalizer(norm="l1")),
            ("classifier", self._classifier_step(alpha)),
        ]
        return Pipeline(steps)

    def fit(self, X, y):
        """Fit on epochs.

        Parameters
        ----------
        X : array-like, shape (n_epochs, n_channels, n_times)
            Volts (any consistent scale).
        y : array-like, shape (n_epochs,)
            Two classes, e.g. 1 = error seen, 0 = correct.

        Returns
        -------
        self
        """
        check_decoder_params(self)
        X = self._check_X(X, fitting=True)
        y = np.asarray(y)
        if y.shape != (X.shape[0],):
            raise ValueError(f"y must have shape ({X.shape[0]},), got {y.shape}")
        check_classification_targets(y)
        classes, counts = np.unique(y, return_counts=True)
        if len(classes) != 2:
            raise ValueError(f"ErrPDecoder needs exactly 2 classes in y, got {classes.tolist()}")
        if counts.min() < 2:
            raise ValueError(f"each class needs at least 2 epochs, got counts {counts.tolist()}")
        self.classes_ = classes
        self.n_channels_, self.n_times_ = X.shape[1], X.shape[2]
        value, scores = self._choose_alpha(X, y, counts)
        if self.classifier == "lr":
            self.alpha_, self.alpha_scores_, self.C_, self.C_scores_ = None, {}, value, scores
        else:
            self.alpha_, self.alpha_scores_, self.C_, self.C_scores_ = value, scores, None, {}
        self.pipeline_ = self._build(X.shape[1], alpha=value).fit(X, y)
        return self

    def _choose_alpha(self, X, y, counts) -> tuple[float, dict[str, float]]:
        """The strength of ``alpha_grid`` (``C_grid`` for ``"lr"``) with the best mean AUC
        over inner folds of the training epochs (see :class:`DecoderSettings`); ``alpha``
        (``C``) when there is no grid or a class has too few epochs for the folds."""
        _check_alpha_grid(self.alpha_grid, self.inner_folds)
        lr = self.classifier == "lr"
        grid = tuple(float(a) for a in ((self.C_grid if lr else self.alpha_grid) or ()))
        folds = int(self.inner_folds)
        if not grid or counts.min() < folds:
            return float(self.C if lr else self.alpha), {}
        from sklearn.metrics import roc_auc_score
        from sklearn.model_selection import StratifiedKFold

        positive = y == self.classes_[1]
        scores = np.zeros((folds, len(grid)))
        # Contiguous folds (no shuffle): epochs are in time order, as a new session would be.
        for i, (train, test) in enumerate(StratifiedKFold(folds).split(X, y)):
            features = self._build(X.shape[1])[:-1]  # every step but the classifier
            f_train = features.fit_transform(X[train], y[train])
            f_test = features.transform(X[test])
            for j, value in enumerate(grid):
                model = self._classifier_step(value).fit(f_train, y[train])
                scores[i, j] = roc_auc_score(positive[test], model.regressor_.predict(f_test))
        mean = scores.mean(axis=0)
        # ties to the stronger penalty: the larger alpha, the smaller C
        sign = -1.0 if lr else 1.0
        best = max(range(len(grid)), key=lambda j: (round(float(mean[j]), 12), sign * grid[j]))
        return grid[best], {repr(a): float(m) for a, m in zip(grid, mean, strict=True)}

    @property
    def threshold_(self) -> float:
        check_is_fitted(self, "pipeline_")
        return self.pipeline_[-1].threshold_

    def decision_function(self, X):
        """Regression output minus threshold, shape (n_epochs,); > 0 means ``classes_[1]``.

        Computed from the fitted steps directly (the same numbers as
        ``pipeline_.decision_function``, tested) to skip scikit-learn's per-step input
        validation, which dominates the latency of decoding one epoch.
        """
        check_is_fitted(self, "pipeline_")
        X = self._check_X(X, fitting=False)
        steps = self.pipeline_.named_steps
        C = steps["xdawncov"].transform(X)
        if "elecsel" in steps:
            idx = steps["elecsel"].subelec_
            C = C[:, idx][:, :, idx]
        T = steps["tangent"].transform(C)
        norms = np.abs(T).sum(axis=1, keepdims=True)
        T = T / np.where(norms == 0, 1.0, norms)  # Normalizer(norm="l1")
        clf = steps["classifier"]
        return T @ clf.regressor_.coef_ + clf.regressor_.intercept_ - clf.threshold_

    def predict(self, X):
        """Labels, shape (n_epochs,)."""
        d = self.decision_function(X)
        return self.classes_[(d > 0).astype(int)]

    def predict_proba(self, X):
        """Probabilities, shape (n_epochs, 2) (see :attr:`ThresholdedRegressor.platt_`)."""
        d = self.decision_function(X)
        p1 = 1.0 / (1.0 + np.exp(-self.pipeline_[-1].platt_ * d))
        return np.column_stack([1.0 - p1, p1])


# --------------------------------------------------------------------------- comparisons
def authors_pipeline(alpha: float = _DEFAULT.alpha, l1_ratio: float = _DEFAULT.l1_ratio):
    """The authors' published pipeline, ported to current pyRiemann / scikit-learn.

    ``XdawnCovariances(nfilter=4, estimator="lwf")`` (pyRiemann's own per-matrix
    Ledoit-Wolf) -> ``ElectrodeSelection(nelec=8, metric="riemann")`` ->
    ``TangentSpace()`` (default Riemannian metric) -> ``Normalizer(norm="l1")`` ->
    ``ElasticNet``, with the paper's plain-accuracy threshold (no class weights).
    The ElasticNet strength is not recoverable offline; it uses the same value as ours.
    """
    from pyriemann.channelselection import ElectrodeSelection
    from pyriemann.estimation import XdawnCovariances
    from pyriemann.tangentspace import TangentSpace
    from sklearn.linear_model import ElasticNet
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import Normalizer

    return make_pipeline(
        XdawnCovariances(nfilter=4, estimator="lwf"),
        ElectrodeSelection(nelec=8, metric="riemann"),
        TangentSpace(),
        Normalizer(norm="l1"),
        ThresholdedRegressor(ElasticNet(alpha=alpha, l1_ratio=l1_ratio), class_weight=None),
    )


def moabb_pipeline():
    """MOABB's ERP pipeline ``XdawnCovariances(nfilter=2, estimator="lwf",
    xdawn_estimator="scm") -> TangentSpace() -> LogisticRegression()``."""
    from pyriemann.estimation import XdawnCovariances
    from pyriemann.tangentspace import TangentSpace
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline

    return make_pipeline(
        XdawnCovariances(nfilter=2, estimator="lwf", xdawn_estimator="scm"),
        TangentSpace(),
        LogisticRegression(max_iter=1000),
    )
