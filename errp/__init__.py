"""ErrP Lab: implicit human feedback (EEG error potentials) for reinforcement learning.

The top-level ``errp`` package holds what ties the project together: the version, the
``errp`` command line and the process supervisor behind ``make run``. The science lives in
``games``, ``eeg`` and ``rl``; the web platform in ``platform/``.
"""

__version__ = "0.1.0"
