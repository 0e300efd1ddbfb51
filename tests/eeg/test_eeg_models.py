"""Safe model files: round trip, no pickle, clear errors."""

from __future__ import annotations

import json
import pickle
import zipfile

import numpy as np
import pytest

from eeg.decoding import ErrPDecoder
from eeg.models import FORMAT, ModelError, load_model, save_model


@pytest.fixture(scope="module")
def fitted(sessions):
    ep = sessions["S01"]["catch"]
    return ErrPDecoder().fit(ep.X, ep.y), ep


def test_round_trip_same_decisions(tmp_path, fitted):
    model, ep = fitted
    path = save_model(tmp_path / "m.errp.npz", model, ch_names=ep.ch_names, sfreq=ep.sfreq,
                      provenance={"subject": "S01", "game": "catch"})  # fmt: skip
    back = load_model(path)
    np.testing.assert_allclose(
        back.decision_function(ep.X), model.decision_function(ep.X), rtol=1e-12
    )
    np.testing.assert_array_equal(back.predict(ep.X), model.predict(ep.X))
    np.testing.assert_allclose(back.predict_proba(ep.X), model.predict_proba(ep.X))
    assert back.get_params() == model.get_params()
    meta = back.metadata_
    assert meta["format"] == FORMAT and meta["provenance"]["game"] == "catch"
    assert meta["ch_names"] == ep.ch_names and meta["sfreq"] == 125.0
    assert {"numpy", "scikit-learn", "pyriemann", "mne"} <= set(meta["versions"])
    assert load_model(path).metadata_["settings"] == model.get_settings().to_dict()


def test_file_holds_no_pickle(tmp_path, fitted):
    model, _ = fitted
    path = save_model(tmp_path / "m.errp.npz", model)
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            head = z.read(name)[:10]
            assert head.startswith(b"\x93NUMPY"), name
    # every array loads with allow_pickle=False (object arrays would refuse)
    with np.load(path, allow_pickle=False) as z:
        for name in z.files:
            assert z[name].dtype != object


def test_pickle_file_is_refused_not_loaded(tmp_path):
    evil = tmp_path / "evil.errp.npz"
    evil.write_bytes(pickle.dumps({"x": 1}))
    with pytest.raises(ModelError, match="not an .npz archive"):
        load_model(evil)
    obj = tmp_path / "obj.npz"
    np.savez(obj, meta=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ModelError, match="not an ErrP Lab model file"):
        load_model(obj)


def test_tampered_arrays_are_detected(tmp_path, fitted):
    model, _ = fitted
    path = save_model(tmp_path / "m.errp.npz", model)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["enet_coef"] = arrays["enet_coef"] * 2 + 0.1
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(ModelError, match="does not reproduce its stored decisions"):
        load_model(bad)
    meta = json.loads(arrays["meta"].tobytes())
    meta["format"] = "errp-decoder/v99"
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(bad, **arrays)
    with pytest.raises(ModelError, match="unsupported model format"):
        load_model(bad)
    with pytest.raises(ModelError, match="no such file"):
        load_model(tmp_path / "missing.npz")


def test_lr_model_round_trip_and_settings(tmp_path, sessions):
    ep = sessions["S01"]["catch"]
    model = ErrPDecoder(classifier="lr", nfilter=2, C_grid=(0.1, 1.0)).fit(ep.X, ep.y)
    pre = {"l_freq": 1.0, "h_freq": 10.0, "filter_order": 4, "tmin": 0.0, "tmax": 0.8,
           "baseline": None, "reject_peak_to_peak": None, "online_pad": 3.0}  # fmt: skip
    path = save_model(tmp_path / "lr.errp.npz", model, ch_names=ep.ch_names, sfreq=ep.sfreq,
                      preprocessing=pre, provenance={"events": {"error": ["96"], "correct": ["1"]}})  # fmt: skip
    back = load_model(path)
    np.testing.assert_allclose(
        back.decision_function(ep.X), model.decision_function(ep.X), rtol=1e-12
    )
    np.testing.assert_allclose(back.predict_proba(ep.X), model.predict_proba(ep.X), rtol=1e-12)
    assert back.get_params() == model.get_params() and back.C_ == model.C_
    meta = load_model(path).metadata_
    assert meta["settings"]["classifier"] == "lr" and meta["C"] == model.C_
    from eeg.models import model_preprocessing

    assert model_preprocessing(back).h_freq == 10.0 and model_preprocessing(back).baseline is None


def test_a_file_from_before_the_classifier_setting_loads_as_paper(tmp_path, fitted):
    model, ep = fitted
    path = save_model(tmp_path / "m.errp.npz", model)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["meta"].tobytes())
    for key in ("classifier", "C", "C_grid"):
        del meta["settings"][key]
    del meta["C"]
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    old = tmp_path / "old.errp.npz"
    np.savez(old, **arrays)
    back = load_model(old)
    assert back.classifier == "paper"
    np.testing.assert_allclose(back.decision_function(ep.X), model.decision_function(ep.X))
