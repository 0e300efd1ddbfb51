"""ErrP Lab's EEG package: markers, recordings, the simulated observer, the decoder.

Modules (import what you need; nothing heavy is imported here, so ``import eeg`` is fast):

- :mod:`eeg.markers` -- the SAP marker grammar (``sap/v1 ...``), numeric codes and side-car
  tables, OpenViBE TCP tagging frames.
- :mod:`eeg.montages` -- the OpenBCI Cyton (8 ch, 250 Hz) and Cyton+Daisy (16 ch, 125 Hz)
  montages with MNE's standard (colin27 10-20) positions.
- :mod:`eeg.simulate` -- the simulated observer: a generative EEG model, cohorts, sessions,
  single epochs for the RL feedback source; parameters in :mod:`eeg.simulate_params`; the
  SNR calibration procedure in :mod:`eeg.calibration` (its result: ``eeg/data/calibration.json``).
- :mod:`eeg.io` -- readers (FIF, EDF/EDF+/BDF, BrainVision, BrainFlow CSV, OpenViBE CSV,
  XDF) into one canonical :class:`mne.io.Raw`, writers (FIF, EDF+, BrainVision) and
  :func:`eeg.io.read_recording`.
- :mod:`eeg.preprocessing` -- band-pass, epochs, baseline, artefact rejection.
- :mod:`eeg.decoding` -- :class:`~eeg.decoding.ErrPDecoder` (Algorithm 1 of the paper) and
  the comparison pipelines.
- :mod:`eeg.models` -- safe save/load of fitted decoders (no pickle).
- :mod:`eeg.evaluation` -- the paper's decoding evaluation (10-fold CV, zero-shot,
  waveforms, subjectivity analyses) returning JSON-able dicts, and the whole evaluation of
  each of the platform's decoding jobs (``evaluate_decoders``, ``evaluate_zero_shot``,
  ``evaluate_subjectivity``).
- :mod:`eeg.labelling` -- decoded labels measured like people's in the manual-labelling
  study: TPR on correct and on wrong moves, label latency, the comparison row.
- :mod:`eeg.figures` -- the data of a decoder's figures (ROC, confusion, waveform, AUC
  interval) as JSON-able dicts.
- :mod:`eeg.moabb_adapter` -- run the decoders on MOABB's ERP datasets (optional MOABB).
- :mod:`eeg.cli` -- ``errp simulate`` and ``errp decode ...`` sub-commands.

Units: every array of EEG samples is in volts (MNE's convention) unless a name says ``_uv``.
Label convention: ``errp = 1`` means "the observer saw an error", ``0`` means "correct".
"""

__all__: list[str] = []
