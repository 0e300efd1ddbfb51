"""Safe save / load of fitted :class:`~eeg.decoding.ErrPDecoder` models (no pickle).

File format ``errp-decoder/v1``: one ``.npz`` archive (a zip of ``.npy`` arrays) read with
``numpy.load(allow_pickle=False)``, so loading a file somebody uploaded never runs code:

- ``meta``: UTF-8 JSON as a uint8 array -- format, decoder settings
  (:class:`~eeg.decoding.DecoderSettings`), class labels, epoch shape, channel names,
  sampling rate, preprocessing settings, training provenance (free-form JSON given by the
  caller, e.g. files, subject, game, numbers of epochs), library versions, creation time;
- the learned arrays of each step: xDAWN filters / patterns / prototypes, the selected
  virtual channels, the tangent-space reference, the linear coefficients and intercept of
  the classifier (``enet_coef`` / ``enet_intercept``: the elastic net of ``"paper"``, or
  the logistic regression of ``"lr"`` with its standardisation folded in), the threshold
  and the Platt scaling;
- the settings in ``meta``: the decoder's (``settings``, with ``classifier``), the
  preprocessing (band, window, baseline), the channels kept (``ch_names``) and, for a
  recording of another task, the event mapping and task in ``provenance``;
- ``probe_X`` / ``probe_decision``: 8 seeded random epochs and the decisions the saved model
  gave them.

:func:`load_model` rebuilds the estimator from the settings and sets the learned arrays,
then checks that it reproduces ``probe_decision`` (rtol 1e-6); a mismatch (e.g. a pyRiemann
release that changed a transform) raises :class:`ModelError` naming the versions, instead
of silently decoding differently.
"""

from __future__ import annotations

import json
import math
import platform
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from eeg.decoding import DecoderSettings, ErrPDecoder
from eeg.preprocessing import PreprocessingSettings

__all__ = [
    "FORMAT",
    "ModelError",
    "library_versions",
    "load_model",
    "save_model",
]

FORMAT = "errp-decoder/v1"
_MAX_META = 10_000_000
_PROBES = 8


class ModelError(ValueError):
    """A model file that cannot be loaded (the message names the file and the problem)."""


class ModelMismatch(ModelError):
    """A model that cannot decode this data: other channels, rate or epoch length."""


def library_versions() -> dict[str, str]:
    """Versions of the libraries a model's numbers depend on."""
    import mne
    import pyriemann
    import scipy
    import sklearn

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "pyriemann": pyriemann.__version__,
        "mne": mne.__version__,
    }


def _probe_X(n_channels: int, n_times: int) -> np.ndarray:
    return np.random.default_rng(20210).standard_normal((_PROBES, n_channels, n_times)) * 1e-5


def _classes_to_json(classes: np.ndarray) -> list:
    return [c.item() if hasattr(c, "item") else c for c in classes]


def save_model(
    path: str | Path,
    model: ErrPDecoder,
    *,
    ch_names: list[str] | None = None,
    sfreq: float | None = None,
    preprocessing: dict | None = None,
    provenance: dict | None = None,
) -> Path:
    """Save a fitted decoder.

    Parameters
    ----------
    path : str or Path
        Written as is (conventionally ``*.errp.npz``).
    model : ErrPDecoder
        Fitted.
    ch_names, sfreq : optional
        The channels and rate of the epochs it was trained on (checked by ``errp decode
        apply`` against new recordings).
    preprocessing : dict or None
        :meth:`eeg.preprocessing.PreprocessingSettings.to_dict` of the training epochs.
    provenance : dict or None
        JSON-able facts about the training data (files, subject, game, counts, ...).

    Returns
    -------
    path : Path
    """
    from sklearn.utils.validation import check_is_fitted

    if not isinstance(model, ErrPDecoder):
        raise TypeError(f"save_model saves ErrPDecoder models, got {type(model).__name__}")
    check_is_fitted(model, "pipeline_")
    pipe = model.pipeline_
    xd = pipe.named_steps["xdawncov"]
    clf = pipe.named_steps["classifier"]
    arrays = {
        "xdawn_filters": xd.Xd_.filters_,
        "xdawn_patterns": xd.Xd_.patterns_,
        "xdawn_evokeds": xd.Xd_.evokeds_,
        "ts_reference": pipe.named_steps["tangent"].reference_,
        "enet_coef": np.atleast_1d(clf.regressor_.coef_),
        "enet_intercept": np.atleast_1d(clf.regressor_.intercept_),
    }
    if "elecsel" in pipe.named_steps:
        arrays["elecsel_subelec"] = np.asarray(pipe.named_steps["elecsel"].subelec_, dtype=np.int64)
    probe = _probe_X(model.n_channels_, model.n_times_)
    meta = {
        "format": FORMAT,
        "settings": model.get_settings().to_dict(),
        "alpha": _strength(getattr(model, "alpha_", model.alpha), model.alpha),
        "C": _strength(getattr(model, "C_", None), None),
        "classes": _classes_to_json(model.classes_),
        "xdawn_classes": _classes_to_json(np.asarray(xd.Xd_.classes_)),
        "n_channels": int(model.n_channels_),
        "n_times": int(model.n_times_),
        "threshold": float(clf.threshold_),
        "platt": float(clf.platt_),
        "ch_names": list(ch_names) if ch_names is not None else None,
        "sfreq": float(sfreq) if sfreq is not None else None,
        "preprocessing": preprocessing,
        "provenance": provenance or {},
        "versions": library_versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    if meta["ch_names"] is not None and len(meta["ch_names"]) != model.n_channels_:
        raise ValueError(
            f"{len(meta['ch_names'])} channel names for a {model.n_channels_}-channel model"
        )
    text = json.dumps(meta, allow_nan=False)
    path = Path(path)
    with open(path, "wb") as f:
        np.savez_compressed(
            f,
            meta=np.frombuffer(text.encode("utf-8"), dtype=np.uint8),
            probe_X=probe,
            probe_decision=model.decision_function(probe),
            **arrays,
        )
    return path


def _strength(value, default) -> float | None:
    value = default if value is None else value
    return None if value is None else float(value)


def _open(path: Path):
    if not path.exists():
        raise ModelError(f"{path}: no such file")
    with open(path, "rb") as f:
        if f.read(4) != b"PK\x03\x04":
            raise ModelError(f"{path}: not an ErrP Lab model file (not an .npz archive)")
    try:
        z = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise ModelError(f"{path}: not an ErrP Lab model file ({exc})") from None
    if not hasattr(z, "files") or "meta" not in z.files:
        raise ModelError(f"{path}: not an ErrP Lab model file (no 'meta' entry)")
    try:
        raw = z["meta"]
    except ValueError as exc:  # object arrays need pickle: refused
        raise ModelError(f"{path}: not an ErrP Lab model file ({exc})") from None
    if raw.dtype != np.uint8 or raw.ndim != 1 or raw.size > _MAX_META:
        raise ModelError(f"{path}: malformed 'meta' entry")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"{path}: 'meta' is not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelError(
            f"{path}: unsupported model format {meta.get('format') if isinstance(meta, dict) else None!r} (expected {FORMAT!r})"
        )
    return z, meta


def _get(z, path: Path, name: str, ndim: int) -> np.ndarray:
    if name not in z.files:
        raise ModelError(f"{path}: missing array {name!r}")
    try:
        a = z[name]
    except ValueError as exc:
        raise ModelError(f"{path}: array {name!r} cannot be read safely ({exc})") from None
    if a.ndim != ndim or a.dtype.kind not in "fi":
        raise ModelError(f"{path}: array {name!r} has shape {a.shape} / dtype {a.dtype}")
    return a


def load_model(path: str | Path) -> ErrPDecoder:
    """Load a decoder saved by :func:`save_model` (never unpickles).

    Returns
    -------
    model : ErrPDecoder
        Fitted; ``model.metadata_`` holds the file's metadata.

    Raises
    ------
    ModelError
        Not a model file, unsupported format, malformed arrays, or the rebuilt model does not
        reproduce its stored probe decisions.
    """
    from sklearn.linear_model import ElasticNet, LinearRegression

    path = Path(path)
    z, meta = _open(path)
    try:
        try:
            saved = dict(meta["settings"])
            # A file from before the strength was chosen by inner CV was fitted at "alpha".
            saved.setdefault("alpha_grid", [])
            settings = DecoderSettings.from_dict(saved)
            n_ch, n_t = int(meta["n_channels"]), int(meta["n_times"])
            classes = np.asarray(meta["classes"])
            xclasses = np.asarray(meta["xdawn_classes"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"{path}: malformed metadata ({exc})") from None
        if classes.shape != (2,):
            raise ModelError(f"{path}: expected 2 classes, got {meta['classes']!r}")
        model = settings.make()
        pipe = model._build(n_ch)
        xd = pipe.named_steps["xdawncov"]
        from pyriemann.spatialfilters import Xdawn

        xd.Xd_ = Xdawn(nfilter=xd.nfilter, classes=xd.classes, estimator=xd.xdawn_estimator)
        xd.Xd_.filters_ = _get(z, path, "xdawn_filters", 2).astype(float)
        xd.Xd_.patterns_ = _get(z, path, "xdawn_patterns", 2).astype(float)
        xd.Xd_.evokeds_ = _get(z, path, "xdawn_evokeds", 2).astype(float)
        xd.Xd_.classes_ = xclasses
        xd.P_ = xd.Xd_.evokeds_
        if xd.Xd_.filters_.shape[1] != n_ch or xd.Xd_.evokeds_.shape[1] != n_t:
            raise ModelError(f"{path}: xDAWN arrays do not match a {n_ch} x {n_t} epoch")
        if "elecsel" in pipe.named_steps:
            pipe.named_steps["elecsel"].subelec_ = [
                int(i) for i in _get(z, path, "elecsel_subelec", 1)
            ]
        ts = pipe.named_steps["tangent"]
        ts.reference_ = _get(z, path, "ts_reference", 2).astype(float)
        n_feat = ts.reference_.shape[0] * (ts.reference_.shape[0] + 1) // 2
        pipe.named_steps["l1"].n_features_in_ = n_feat
        clf = pipe.named_steps["classifier"]
        if settings.classifier == "lr":
            reg = LinearRegression()
        else:
            reg = ElasticNet(alpha=settings.alpha, l1_ratio=settings.l1_ratio)
        reg.coef_ = _get(z, path, "enet_coef", 1).astype(float)
        reg.intercept_ = float(_get(z, path, "enet_intercept", 1)[0])
        reg.n_features_in_ = n_feat
        if reg.coef_.shape != (n_feat,):
            raise ModelError(f"{path}: {reg.coef_.shape[0]} coefficients for {n_feat} features")
        clf.regressor_ = reg
        clf.classes_ = classes
        clf.threshold_ = float(meta["threshold"])
        clf.platt_ = float(meta["platt"])
        clf.n_features_in_ = n_feat
        model.pipeline_ = pipe
        model.classes_ = classes
        model.n_channels_, model.n_times_ = n_ch, n_t
        model.metadata_ = meta
        try:
            if settings.classifier == "lr":
                model.alpha_, model.C_ = None, float(meta.get("C", settings.C))
            else:
                model.alpha_, model.C_ = float(meta.get("alpha", settings.alpha)), None
        except (TypeError, ValueError):
            raise ModelError(
                f"{path}: malformed metadata (alpha {meta.get('alpha')!r}, C {meta.get('C')!r})"
            ) from None
        model.alpha_scores_, model.C_scores_ = {}, {}
        probe = _get(z, path, "probe_X", 3)
        expected = _get(z, path, "probe_decision", 1)
    finally:
        z.close()
    try:
        got = model.decision_function(probe)
    except Exception as exc:  # a rebuilt pipeline that cannot run is a broken file
        raise ModelError(f"{path}: the rebuilt model fails on its probe epochs ({exc})") from None
    if not np.allclose(got, expected, rtol=1e-6, atol=1e-9):
        raise ModelError(
            f"{path}: the rebuilt model does not reproduce its stored decisions (max diff "
            f"{np.abs(got - expected).max():.3g}); saved with {meta.get('versions')}, running "
            f"{library_versions()}"
        )
    return model


# --------------------------------------------------------------------------- fitting a stream
def model_preprocessing(model) -> PreprocessingSettings:
    """The preprocessing a model was fitted with (its metadata; the defaults if absent)."""
    meta = getattr(model, "metadata_", {}) or {}
    pre = meta.get("preprocessing")
    return PreprocessingSettings.from_dict(pre) if pre else PreprocessingSettings()


def check_model_fits(model, ch_names: Sequence[str], sfreq: float) -> list[int]:
    """Check that ``model`` can decode a stream; return the stream rows it reads.

    Parameters
    ----------
    model : ErrPDecoder
        Loaded with :func:`eeg.models.load_model` (its ``metadata_`` names its channels
        and sampling rate).
    ch_names : sequence of str
        The stream's channel names.
    sfreq : float
        The stream's nominal sampling rate, Hz.

    Returns
    -------
    picks : list of int
        Rows of the stream, in the model's channel order.

    Raises
    ------
    ModelMismatch
        The model has no channel names / rate, trained on channels the stream lacks, on
        another sampling rate, or on epochs of another length.
    """
    meta = getattr(model, "metadata_", None) or {}
    where = meta.get("source") or "the model"
    if not hasattr(model, "pipeline_"):
        raise ModelMismatch(f"{where}: the model is not fitted")
    names, rate = meta.get("ch_names"), meta.get("sfreq")
    if not names or rate is None:
        raise ModelMismatch(
            f"{where}: the model file does not record its channel names and sampling rate "
            "(save it with eeg.models.save_model(..., ch_names=..., sfreq=...))"
        )
    if not math.isclose(float(rate), float(sfreq), rel_tol=1e-6):
        raise ModelMismatch(
            f"{where}: the model was trained at {float(rate):g} Hz, the stream is at "
            f"{float(sfreq):g} Hz"
        )
    stream = list(ch_names)
    missing = [c for c in names if c not in stream]
    if missing:
        raise ModelMismatch(
            f"{where}: the model was trained on channels the stream lacks: {', '.join(missing)} "
            f"(stream: {', '.join(stream)})"
        )
    classes = [c.item() if hasattr(c, "item") else c for c in model.classes_]
    if classes != [0, 1]:
        raise ModelMismatch(
            f"{where}: the model's classes are {classes}, expected [0, 1] (1 = ErrP)"
        )
    settings = model_preprocessing(model)
    n_times = int(round(settings.tmax * sfreq)) - int(round(settings.tmin * sfreq)) + 1
    if n_times != model.n_times_ or len(names) != model.n_channels_:
        raise ModelMismatch(
            f"{where}: epochs here would be {len(names)} x {n_times}; the model was fitted on "
            f"{model.n_channels_} x {model.n_times_}"
        )
    return [stream.index(c) for c in names]
