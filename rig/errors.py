"""Errors of the lab rig."""

from __future__ import annotations

__all__ = ["RigError"]


class RigError(RuntimeError):
    """A rig set-up problem found before (or while) a session runs, in words a lab can act on:
    a missing or busy serial port, an absent LSL stream, a board that does not answer, a
    display that cannot open, an output file that already exists."""
