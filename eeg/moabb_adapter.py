"""MOABB adapter: benchmark the ErrP decoder on MOABB's ERP datasets (e.g. BNCI2015_013).

:class:`eeg.decoding.ErrPDecoder` already is what MOABB expects of a pipeline: a
scikit-learn classifier on epochs ``(n_trials, n_channels, n_times)`` with any two labels
(MOABB's P300 paradigm gives ``"Target"`` / ``"NonTarget"``; the positive class is
``classes_[1] = "Target"``, the error trials of BNCI2015_013) and a ``decision_function``
for its ROC-AUC scoring. This module supplies the pipelines and a one-call evaluation.

A lab with internet runs::

    from eeg.moabb_adapter import evaluate_on_moabb
    results = evaluate_on_moabb("BNCI2015_013")   # downloads the dataset on first use

Offline, the tests run the same code on MOABB's ``FakeDataset``. MOABB is optional (not a
dependency of ErrP Lab); it is imported only here.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["evaluate_on_moabb", "moabb_pipelines"]


def moabb_pipelines() -> dict:
    """``{name: unfitted pipeline}``: ours, the authors' published one, MOABB's ERP baseline."""
    from eeg.decoding import ErrPDecoder, authors_pipeline, moabb_pipeline

    return {
        "ErrPLab-Algorithm1": ErrPDecoder(),
        "Authors-XdawnCov-ElecSel-TS-L1-ENet": authors_pipeline(),
        "MOABB-XdawnCov-TS-LR": moabb_pipeline(),
    }


def evaluate_on_moabb(
    dataset="BNCI2015_013",
    *,
    subjects: list[int] | None = None,
    pipelines: dict | None = None,
    fmin: float = 0.5,
    fmax: float = 40.0,
    resample: float | None = None,
    results_dir: str | Path | None = None,
    n_jobs: int = 1,
):
    """Within-session evaluation (MOABB's 5-fold ROC-AUC) of the pipelines on a dataset.

    Parameters
    ----------
    dataset : str or moabb dataset
        A dataset instance, or the name of a class in :mod:`moabb.datasets`.
    subjects : list of int or None
        Restrict to these subjects (default all).
    pipelines : dict or None
        Default :func:`moabb_pipelines`.
    fmin, fmax : float
        Band-pass of MOABB's P300 paradigm (default the paper's 0.5-40 Hz).
    resample : float or None
        Resampling rate of the paradigm.
    results_dir : path or None
        Where MOABB keeps its HDF5 results (default a temporary folder).

    Returns
    -------
    results : pandas.DataFrame
        One row per pipeline, subject and session: ``score`` (ROC-AUC), ``time`` (fit s), ...
    """
    import tempfile

    import moabb.datasets
    from moabb.evaluations import WithinSessionEvaluation
    from moabb.paradigms import P300

    if isinstance(dataset, str):
        try:
            dataset = getattr(moabb.datasets, dataset)()
        except AttributeError:
            raise ValueError(f"MOABB has no dataset {dataset!r}") from None
    if subjects is not None:
        dataset.subject_list = [s for s in dataset.subject_list if s in set(subjects)]
    paradigm = P300(fmin=fmin, fmax=fmax, resample=resample)
    with tempfile.TemporaryDirectory() as tmp:
        evaluation = WithinSessionEvaluation(
            paradigm=paradigm,
            datasets=[dataset],
            overwrite=True,
            n_jobs=n_jobs,
            hdf5_path=str(results_dir or tmp),
            save_model=False,
        )
        return evaluation.process(pipelines or moabb_pipelines())
