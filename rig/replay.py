"""Offline decoding of a recorded session by the online decoder's own path: replaying a
session gives the labels live decoding gave (:func:`decode_recording`)."""

from __future__ import annotations

import logging
import time

from eeg.markers import format_marker
from eeg.models import check_model_fits, model_preprocessing
from rig.label_text import OnlineLabel
from rig.online import decode_window

logger = logging.getLogger(__name__)


def decode_recording(raw, model, *, pre_pad: float | None = None) -> list[OnlineLabel]:
    """Offline decoding of a recorded session by the online decoder's own path.

    Each SAP annotation at sample ``round(onset * sfreq)`` gets the window, filter and model
    :class:`OnlineDecoder` would use on the live stream, so replaying the recording gives
    the same labels.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        A recording with SAP annotations (any reader of :mod:`eeg.io`).
    model : ErrPDecoder
        With metadata (checked against the recording's channels and rate).
    pre_pad : float or None
        As in :class:`OnlineDecoder`.

    Returns
    -------
    labels : list of OnlineLabel
        One per SAP whose window lies inside the recording (``window_end`` and
        ``published`` are seconds from the first sample; ``decode_s`` is measured).
    """
    from eeg.io.base import saps_from_raw

    sfreq = float(raw.info["sfreq"])
    picks = check_model_fits(model, raw.ch_names, sfreq)
    settings = model_preprocessing(model)
    pad = settings.online_pad if pre_pad is None else float(pre_pad)
    i_start = int(round(settings.window_start * sfreq)) - int(round(pad * sfreq))
    i_end = int(round(settings.tmax * sfreq))
    data = raw.get_data(picks=picks)
    out = []
    for ticket, sap in enumerate(saps_from_raw(raw)):
        onset = int(round(sap.onset * sfreq))
        if onset + i_end >= data.shape[1]:
            logger.warning("SAP %s: epoch window outside the data", format_marker(sap))
            continue
        start = max(0, onset + i_start)
        t0, c0 = time.perf_counter(), time.thread_time()
        decision, probability = decode_window(
            model, data[:, start : onset + i_end + 1], sfreq, onset - start, settings
        )
        took, cpu = time.perf_counter() - t0, time.thread_time() - c0
        end_t = (onset + i_end) / sfreq
        out.append(
            OnlineLabel(
                sap,
                ticket,
                float(sap.onset),
                onset,
                int(decision > 0),
                decision,
                probability,
                end_t,
                end_t,
                took,
                cpu,
            )  # fmt: skip
        )
    return out
