"""Lab Streaming Layer on the rig: a loopback-only configuration, stream helpers, the clock.

Importing this module points ``LSLAPICFG`` at :file:`rig/lsl_loopback.cfg` (machine-scope
discovery, IPv6 off, ``KnownPeers = {127.0.0.1}``) *before* pylsl is imported, so streams
never leave this machine in tests, benchmarks and demos. A lab whose amplifier publishes LSL
from another PC sets ``LSLAPICFG`` to its own file before starting ``errp`` (an existing
value is kept) or sets ``ERRP_LSL_NETWORK=1`` to use liblsl's defaults. Always
``import rig.lsl`` before ``pylsl`` (liblsl reads its configuration once, on first use).

Every timestamp of the rig is on :func:`local_clock` (liblsl's steady clock, seconds): LSL
samples, marker onsets returned by :meth:`rig.session.ObservationSession.show`, and the
timestamps :class:`rig.acquisition.EEGSource` returns.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import uuid
from pathlib import Path

from rig.errors import RigError

LOOPBACK_CONFIG = Path(__file__).with_name("lsl_loopback.cfg")
"""The project's loopback-only liblsl configuration file."""

logger = logging.getLogger(__name__)


def _configure() -> None:
    # rig/__init__.py has set LSLAPICFG already (before any pylsl import in a rig process);
    # this repeats it for the record and warns when liblsl may have been configured without it
    if os.environ.get("ERRP_LSL_NETWORK") == "1":
        return
    if "pylsl" in sys.modules and "LSLAPICFG" not in os.environ:
        logger.warning(
            "pylsl was imported before rig.lsl: liblsl may already have read its default "
            "(network-wide) configuration"
        )
    os.environ.setdefault("LSLAPICFG", str(LOOPBACK_CONFIG))


_configure()

import pylsl  # noqa: E402  (after LSLAPICFG is set)

__all__ = [
    "LOOPBACK_CONFIG",
    "create_eeg_outlet",
    "create_marker_outlet",
    "local_clock",
    "new_source_id",
    "resolve_stream",
]

local_clock = pylsl.local_clock
"""Seconds on liblsl's clock (monotonic); the time base of every rig timestamp."""


def new_source_id(prefix: str = "errp") -> str:
    """A unique LSL ``source_id`` (``<prefix>-<uuid4 hex>``)."""
    return f"{prefix}-{uuid.uuid4().hex}"


def create_eeg_outlet(
    name: str,
    ch_names: list[str],
    sfreq: float,
    *,
    source_id: str | None = None,
    unit: str = "microvolts",
    chunk_size: int = 0,
    manufacturer: str = "ErrP Lab",
) -> pylsl.StreamOutlet:
    """An LSL outlet of type ``EEG`` (float32), with channel labels and units in its XML.

    Parameters
    ----------
    name : str
        Stream name (what LabRecorder shows).
    ch_names : list of str
        Channel labels, in sample order.
    sfreq : float
        Nominal sampling rate, Hz.
    source_id : str or None
        Unique id of the device (default: a fresh uuid).
    unit : str
        Unit of the values, written in every channel's ``unit`` (``"microvolts"`` as OpenBCI
        and most amplifiers publish; ``"volts"`` also understood by :class:`rig.acquisition.LSLSource`).
    """
    info = pylsl.StreamInfo(
        name, "EEG", len(ch_names), float(sfreq), pylsl.cf_float32, source_id or new_source_id()
    )
    channels = info.desc().append_child("channels")
    for label in ch_names:
        ch = channels.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
        ch.append_child_value("type", "EEG")
    info.desc().append_child_value("manufacturer", manufacturer)
    return pylsl.StreamOutlet(info, chunk_size=chunk_size)


def create_marker_outlet(name: str, *, source_id: str | None = None) -> pylsl.StreamOutlet:
    """An LSL outlet of type ``Markers``: irregular rate, one string channel (the ``sap/v1``
    marker text of :mod:`eeg.markers`)."""
    info = pylsl.StreamInfo(
        name, "Markers", 1, pylsl.IRREGULAR_RATE, pylsl.cf_string, source_id or new_source_id()
    )
    info.desc().append_child_value("grammar", "sap/v1 (eeg.markers)")
    return pylsl.StreamOutlet(info)


def resolve_stream(
    *,
    name: str | None = None,
    source_id: str | None = None,
    type: str | None = None,
    timeout: float = 5.0,
) -> pylsl.StreamInfo:
    """Find one LSL stream by name, source id and/or type, or raise :class:`RigError`.

    Parameters
    ----------
    name, source_id, type : str or None
        Properties the stream must have (at least one).
    timeout : float
        Seconds to wait for it.

    Returns
    -------
    info : pylsl.StreamInfo

    Raises
    ------
    RigError
        No such stream within ``timeout``, or several match (give its source id).
    """
    props = {"name": name, "source_id": source_id, "type": type}
    given = {k: v for k, v in props.items() if v}
    if not given:
        raise ValueError("resolve_stream needs a name, source_id or type")
    # liblsl's one-shot resolvers sometimes take ~5 s whatever their timeout; a continuous
    # resolver polled here keeps the timeout. Query the most specific property, filter the rest.
    key = next(k for k in ("source_id", "name", "type") if k in given)

    def matches(info: pylsl.StreamInfo) -> bool:
        values = {"name": info.name(), "source_id": info.source_id(), "type": info.type()}
        return all(values[k] == v for k, v in given.items())

    resolver = pylsl.ContinuousResolver(prop=key, value=given[key], forget_after=5.0)
    start = time.monotonic()
    found: list[pylsl.StreamInfo] = []
    first_seen = None
    while time.monotonic() - start < float(timeout):
        found = [i for i in resolver.results() if matches(i)]
        if found and first_seen is None:
            first_seen = time.monotonic()
        if first_seen is not None and time.monotonic() - first_seen >= 0.2:
            break  # give duplicates a moment to answer too
        time.sleep(0.02)
    del resolver
    described = ", ".join(f"{k}={v!r}" for k, v in props.items() if v)
    if not found:
        scope = "this machine (LSLAPICFG loopback)" if _loopback() else "the network"
        raise RigError(
            f"no LSL stream with {described} found on {scope} within {timeout:g} s: is the "
            "amplifier's LSL app (or 'errp rig virtual-subject') running?"
        )
    ids = {info.source_id() for info in found}
    if len(ids) > 1:
        raise RigError(
            f"{len(ids)} LSL streams match {described} (source ids {', '.join(sorted(ids))}): "
            "name the one to use by its source id"
        )
    return found[0]


def _loopback() -> bool:
    return os.environ.get("LSLAPICFG") == str(LOOPBACK_CONFIG)
