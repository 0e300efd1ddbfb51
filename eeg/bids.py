"""EEG-BIDS datasets of ErrP Lab recordings, with MNE-BIDS: the one writer behind the
platform's export (``recordings.bids``) and ``errp simulate --format bids``.

What a dataset holds, per recording (``sub-<label>/eeg/sub-<label>_task-<game>_run-<n>_*``):
the EEG as EDF, ``channels.tsv``, the ``eeg.json`` side-car (power-line frequency and
reference as given, ``n/a`` when unknown: never guessed) and ``events.tsv``, one row per
state-action pair shown, with

- ``trial_type`` = the oracle's outcome (``correct``, ``commission``, ``omission``,
  ``unknown``) and ``value`` = its code, the same in every file (:data:`OUTCOME_CODES`);
- the SAP fields as extra columns (:data:`EXTRA_COLUMNS`), each described in
  ``events.json``.

:func:`finish_dataset` adds ``dataset_description.json``, a README, and the producer's own
metadata under ``sourcedata/`` (which BIDS reserves for it, so validators leave it alone).
Nothing here imports Django.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from eeg.io.base import saps_from_raw
from eeg.preprocessing import EpochSet, sap_table

OUTCOME_CODES: dict[str, int] = dict(EpochSet.EVENT_CODES)
"""``trial_type`` -> ``value``: correct 1, commission 2, omission 3, unknown 4."""

EXTRA_COLUMNS: dict[str, str] = {
    "game": "The game the agent played: wobble, catch or maze.",
    "episode": "Episode index within the session, from 0.",
    "step": "Step index within the episode, from 0.",
    "state": "The game's symbolic state before the action ('row:column' on the maze).",
    "action": "The action's index in the game's action space.",
    "next_state": "The symbolic state after the action.",
    "outcome": "The oracle's verdict on the action: correct, commission (moved to a wrong "
    "place), omission (stayed: a wall bump or a wrong no-op) or unknown.",
    "sap": "The whole marker as recorded (ErrP Lab's sap/v1 text).",
}
"""The extra columns of ``events.tsv`` and their descriptions (``events.json``)."""


TRIAL_TYPE = "The oracle's outcome of the action shown at this onset (see Levels)."


def subject_labels(codes) -> dict[str, str]:
    """A BIDS subject label per subject code, never the same folder for two codes.

    BIDS labels hold letters and digits only, so ``S-07`` cannot keep its dash; and on a
    case-insensitive file system (macOS, Windows: where the dataset is unzipped) ``sub-S07``
    and ``sub-s07`` are one folder. So: a code that is already a label keeps it unless
    another code equals it ignoring case; every other code gets its letters and digits, then
    ``x`` and a prefix of its SHA-256 (6 hex digits, longer, then a counter, until the label
    differs ignoring case from every label given so far). Codes that are labels are served
    first, so ``S07`` stays ``S07`` whatever else is exported with it.

    Parameters
    ----------
    codes : iterable of str
        Subject codes (repeats are fine).

    Returns
    -------
    labels : dict
        ``code -> label``: injective, and injective ignoring case.
    """
    import hashlib

    unique = sorted(set(codes))

    def plain(code: str) -> str:
        return "".join(ch for ch in code if ch.isascii() and ch.isalnum())

    folded: dict[str, int] = {}
    for code in unique:
        folded[code.lower()] = folded.get(code.lower(), 0) + 1
    # the codes that can keep themselves: already labels, alone in their case-folded form
    keeps = [c for c in unique if plain(c) == c and folded[c.lower()] == 1]
    labels: dict[str, str] = {code: code for code in keeps}
    taken = {code.lower() for code in keeps}
    for code in unique:
        if code in labels:
            continue
        digest = hashlib.sha256(code.encode()).hexdigest()
        candidates = [f"{plain(code)}x{digest[:n]}" for n in (6, 8, 12, 16, 64)]
        label = next((c for c in candidates if c.lower() not in taken), None)
        counter = 2
        while label is None:  # pragma: no cover - needs a 64-digit SHA-256 collision
            if f"{candidates[-1]}{counter}".lower() not in taken:
                label = f"{candidates[-1]}{counter}"
            counter += 1
        labels[code] = label
        taken.add(label.lower())
    return labels


def write_bids_recording(
    raw,
    root: str | Path,
    *,
    subject: str,
    task: str,
    run: int | None = None,
    line_freq: float | None = None,
    reference: str | None = None,
):
    """Write one recording into the BIDS dataset at ``root``.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        The canonical recording (volts, ``sap/v1`` annotations).
    subject, task : str
        BIDS labels (letters and digits); the task is the game.
    run : int or None
    line_freq : float or None
        Power-line frequency (Hz) where the recording was made; the raw's own
        ``info["line_freq"]`` wins; None: ``n/a``.
    reference : str or None
        The EEG reference (``EEGReference``), e.g. ``"Cz"`` or ``"linked mastoids"``; None:
        ``n/a``.

    Returns
    -------
    mne_bids.BIDSPath
        The path of the written EEG file.
    """
    from mne_bids import BIDSPath, update_sidecar_json, write_raw_bids

    saps = saps_from_raw(raw)
    annotations = raw.annotations
    descriptions = [
        d for d in annotations.description if str(d).startswith("sap/")
    ]  # the markers, in the order saps_from_raw parsed them
    raw = raw.copy().set_annotations(None)  # events come from the SAPs, not twice
    raw.info["line_freq"] = raw.info.get("line_freq") or line_freq
    sfreq = float(raw.info["sfreq"])
    samples = raw.first_samp + np.round(np.array([s.onset for s in saps]) * sfreq).astype(int)
    codes = np.array([OUTCOME_CODES.get(s.outcome, OUTCOME_CODES["unknown"]) for s in saps])
    events = np.column_stack([samples, np.zeros_like(samples), codes]).astype(int)
    present = {name: code for name, code in OUTCOME_CODES.items() if code in set(codes)}
    # With event metadata, MNE-BIDS takes trial_type from it (the first column below).
    metadata = sap_table(saps)
    metadata.insert(
        0, "trial_type", [o if o in OUTCOME_CODES else "unknown" for o in metadata["outcome"]]
    )
    metadata["sap"] = descriptions if len(descriptions) == len(saps) else [""] * len(saps)
    bids_path = BIDSPath(subject=subject, task=task, run=run, datatype="eeg", root=Path(root))
    write_raw_bids(
        raw,
        bids_path,
        events=events if len(saps) else None,
        event_id=present or None,
        event_metadata=metadata if len(saps) else None,
        extra_columns_descriptions={"trial_type": TRIAL_TYPE, **EXTRA_COLUMNS}
        if len(saps)
        else None,
        format="EDF",
        allow_preload=True,
        overwrite=True,
        verbose="error",
    )
    sidecar = bids_path.copy().update(suffix="eeg", extension=".json")
    update_sidecar_json(sidecar, {"EEGReference": reference or "n/a"})
    _describe_outcome_levels(bids_path)
    return bids_path


def _describe_outcome_levels(bids_path) -> None:
    """``events.json``: ``trial_type``'s levels and ``value``'s codes, described."""
    events_json = bids_path.copy().update(suffix="events", extension=".json").fpath
    data: dict[str, Any] = json.loads(events_json.read_text()) if events_json.exists() else {}
    data["trial_type"] = {
        "LongName": "Outcome of the action shown",
        "Description": "The game oracle's verdict on the agent's action at this onset.",
        "Levels": {
            "correct": "The action was one an optimal agent takes.",
            "commission": "The agent moved to a wrong place.",
            "omission": "The agent stayed: a wall bump or a wrong no-op.",
            "unknown": "The oracle could not tell.",
        },
    }
    data["value"] = {
        "Description": "Code of trial_type, the same in every file of every ErrP Lab dataset.",
        "Levels": {str(code): name for name, code in OUTCOME_CODES.items()},
    }
    events_json.write_text(json.dumps(data, indent=2))


def finish_dataset(
    root: str | Path,
    *,
    name: str,
    readme: str,
    source_metadata: Mapping[str, Any] | None = None,
) -> Path:
    """``dataset_description.json``, ``README`` and ``sourcedata/errp-lab.json``."""
    from mne_bids import make_dataset_description

    root = Path(root)
    make_dataset_description(
        path=root,
        name=name,
        dataset_type="raw",
        authors=["ErrP Lab"],
        overwrite=True,
        verbose="error",
    )
    (root / "README").write_text(readme)
    if source_metadata is not None:
        (root / "sourcedata").mkdir(exist_ok=True)
        (root / "sourcedata" / "errp-lab.json").write_text(json.dumps(source_metadata, indent=1))
    return root
