"""Readers that behave as a reader fed a hostile file might (used by test_upload_sandbox.py
through ``recordings.sandbox.read_to_fif(..., reader="module:function")``)."""

from __future__ import annotations

import time

import numpy as np


def hungry(path, **kwargs):
    """Allocates far more than any budget: 64 GiB."""
    block = np.ones((8, 1024, 1024, 1024), dtype=np.float64)
    return block  # never reached


def slow(path, **kwargs):
    time.sleep(60)


def crashing(path, **kwargs):
    import os

    os._exit(7)


def leaky(path, **kwargs):
    raise RuntimeError(f"cannot parse {path}: root:x:0:0 (a file's contents)")
