"""The authors' ErrP decoder, as their public code runs it.

Their notebooks (``errp_riemann.ipynb``, ``errp_proposed.ipynb``) and ``pipeline_riemann`` in
``motivation_results/rl_errp.py`` (``meagmohit/errp_decode``) decode with, in order:

1. a causal Butterworth band-pass 1-15 Hz, order 4 (``scipy.signal.lfilter``) on the
   continuous signal (:func:`authors_epochs`);
2. epochs from one sample before the 0.2 s pre-stimulus window to 0.8 s after the marker
   (``sigF[idx - 1 - 25 : idx + 100]`` at 125 Hz, ``idx`` the first sample after the marker);
3. artefact rejection: an epoch is dropped when on any channel two adjacent samples differ by
   more than 75 uV or its peak-to-peak exceeds 150 uV (on the step-1 signal);
4. random under-sampling of the majority class before fitting (``RandomUnderSampler``);
5. per epoch (:class:`AuthorsDecoder`): the mean of the first 0.2 s (before step 6), a second
   causal band-pass 1-10 Hz along the epoch, the pre-stimulus part cut off, that mean
   subtracted;
6. ``XdawnCovariances(4, estimator='lwf', xdawn_estimator='lwf')`` ->
   ``ElectrodeSelection(8, 'riemann')`` -> ``TangentSpace('riemann')`` -> ``Normalizer('l1')``
   -> ``SGDClassifier(loss='squared_hinge', penalty='elasticnet', l1_ratio=0.5,
   alpha=0.002, max_iter=1000, tol=1e-3)`` calibrated by isotonic regression
   (``CalibratedClassifierCV(cv=2)``).

Units: their amplifier files are in microvolts; MNE's ``Raw`` holds volts, so the rejection
thresholds are 75e-6 and 150e-6 V here. Their labels are 1 = no ErrP; ours are 1 = ErrP: the
classifier is the same, its probability of class 1 is our ErrP probability.
"""

from __future__ import annotations

import bisect
import logging
import warnings

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils.multiclass import check_classification_targets

from eeg.preprocessing import EpochSet, labels_from_saps

logger = logging.getLogger(__name__)

CONTINUOUS_BAND = (1.0, 15.0)
EPOCH_BAND = (1.0, 10.0)
FILTER_ORDER = 4
BASELINE_S = 0.2
WINDOW_S = 0.8
JUMP_LIMIT_V = 75e-6
PEAK_TO_PEAK_LIMIT_V = 150e-6


def _causal_bandpass(data: np.ndarray, band: tuple[float, float], sfreq: float, axis: int):
    from scipy.signal import butter, lfilter

    b, a = butter(FILTER_ORDER, np.asarray(band) / (sfreq / 2.0), btype="bandpass")
    return lfilter(b, a, data, axis=axis)


def authors_epochs(raw, *, picks: str | list[str] = "eeg") -> EpochSet:
    """Steps 1-3: causal 1-15 Hz, their epoch window, their artefact rejection.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        Volts, with SAP annotations.

    Returns
    -------
    epochs : EpochSet
        ``X`` of shape (n_epochs, n_channels, 1 + 0.2 sfreq + 0.8 sfreq): the pre-stimulus
        part is kept for :class:`AuthorsDecoder`'s baseline. Rejected epochs are in
        ``dropped``.
    """
    from eeg.io.base import saps_from_raw
    from eeg.preprocessing import _pick_indices

    sfreq = float(raw.info["sfreq"])
    idx = _pick_indices(raw, picks)
    data = raw.get_data(picks=idx)
    filtered = _causal_bandpass(data, CONTINUOUS_BAND, sfreq, axis=1)
    base, win = int(BASELINE_S * sfreq), int(WINDOW_S * sfreq)
    times = list(raw.times)
    saps = saps_from_raw(raw)
    X, kept, dropped = [], [], []
    for sap in saps:
        i = bisect.bisect(times, sap.onset)  # their bisect(EEG[:, 0], time)
        lo, hi = i - 1 - base, i + win
        if lo < 0 or hi > filtered.shape[1]:
            dropped.append((sap, "epoch window outside the data"))
            continue
        epoch = filtered[:, lo:hi]
        jump = np.abs(np.diff(epoch, axis=1)).max(axis=1)
        ptp = epoch.max(axis=1) - epoch.min(axis=1)
        if (jump > JUMP_LIMIT_V).any() or (ptp > PEAK_TO_PEAK_LIMIT_V).any():
            dropped.append((sap, "artefact (jump > 75 uV or peak-to-peak > 150 uV)"))
            continue
        X.append(epoch)
        kept.append(sap)
    n_times = 1 + base + win
    X_arr = np.asarray(X).reshape(len(X), len(idx), n_times)
    ch_names = [raw.ch_names[i] for i in idx]
    epoch_times = (np.arange(n_times) - (1 + base)) / sfreq
    return EpochSet(
        X_arr, labels_from_saps(kept), kept, epoch_times, ch_names, sfreq, dropped, "memory"
    )


class AuthorsDecoder(ClassifierMixin, BaseEstimator):
    """Steps 4-6 on :func:`authors_epochs` output (X of shape (n, channels, 1 + 0.2 s + 0.8 s)).

    Parameters
    ----------
    sfreq : float
        Sampling rate of the epochs (their 125 Hz).
    alpha, l1_ratio : float
        The SGD classifier's elastic net (theirs: 0.002, 0.5).
    undersample : bool
        Random under-sampling of the majority class before fitting (theirs: yes).
    random_state : int
        Seeds the under-sampling and the SGD classifier.
    """

    def __init__(
        self,
        sfreq: float = 125.0,
        alpha: float = 0.002,
        l1_ratio: float = 0.5,
        undersample: bool = True,
        random_state: int = 0,
    ):
        self.sfreq = sfreq
        self.alpha = alpha
        self.l1_ratio = l1_ratio
        self.undersample = undersample
        self.random_state = random_state

    def _epochs(self, X: np.ndarray) -> np.ndarray:
        base = int(BASELINE_S * self.sfreq)
        mean = X[:, :, :base].mean(axis=2, keepdims=True)  # before the second filter, as theirs
        refiltered = _causal_bandpass(X, EPOCH_BAND, self.sfreq, axis=2)
        return refiltered[:, :, base:] - mean

    def fit(self, X, y):
        from pyriemann.channelselection import ElectrodeSelection
        from pyriemann.estimation import XdawnCovariances
        from pyriemann.tangentspace import TangentSpace
        from sklearn.calibration import CalibratedClassifierCV
        from sklearn.linear_model import SGDClassifier
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import Normalizer

        X = np.asarray(X, dtype=float)
        y = np.asarray(y)
        check_classification_targets(y)
        if X.ndim != 3 or len(X) != len(y):
            raise ValueError("X must be (n_epochs, n_channels, n_times) with one label per epoch")
        self.classes_ = np.unique(y)
        if len(self.classes_) != 2:
            raise ValueError(f"need two classes, got {self.classes_.tolist()}")
        rng = np.random.default_rng(self.random_state)
        keep = np.arange(len(y))
        if self.undersample:
            n = min(np.sum(y == c) for c in self.classes_)
            keep = np.sort(
                np.concatenate(
                    [rng.choice(np.flatnonzero(y == c), n, replace=False) for c in self.classes_]
                )
            )
        Xe = self._epochs(X[keep])
        self.features_ = make_pipeline(
            XdawnCovariances(nfilter=4, estimator="lwf", xdawn_estimator="lwf"),
            ElectrodeSelection(nelec=8, metric="riemann"),
            TangentSpace(metric="riemann"),
            Normalizer(norm="l1"),
        ).fit(Xe, y[keep])
        sgd = SGDClassifier(
            loss="squared_hinge",
            penalty="elasticnet",
            l1_ratio=self.l1_ratio,
            alpha=self.alpha,
            max_iter=1000,
            tol=1e-3,
            random_state=self.random_state,
        )
        with warnings.catch_warnings():
            # Their max_iter=1000 often stops before SGD's tolerance is met; kept as theirs.
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.calibrated_ = CalibratedClassifierCV(sgd, cv=2, method="isotonic").fit(
                self.features_.transform(Xe), y[keep]
            )
        return self

    def predict_proba(self, X) -> np.ndarray:
        features = self.features_.transform(self._epochs(np.asarray(X, dtype=float)))
        return self.calibrated_.predict_proba(features)

    def decision_function(self, X) -> np.ndarray:
        """Probability of ``classes_[1]`` (1 = ErrP), for AUCs."""
        return self.predict_proba(X)[:, 1]

    def predict(self, X) -> np.ndarray:
        return self.classes_[(self.decision_function(X) >= 0.5).astype(int)]
