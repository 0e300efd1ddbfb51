"""The lab rig side of ErrP Lab: live observation sessions (display, markers to BrainFlow /
LSL / OpenViBE, acquisition from BrainFlow boards or LSL, continuous recording), a virtual
subject for machines without an amplifier, and uploads to the platform. See rig/README.md.

Importing any ``rig`` module points ``LSLAPICFG`` at the loopback-only liblsl configuration
(:mod:`rig.lsl`) unless it is already set or ``ERRP_LSL_NETWORK=1``, so that pylsl, whenever
it is imported after, keeps Lab Streaming Layer on this machine.
"""

import os
from pathlib import Path

if os.environ.get("ERRP_LSL_NETWORK") != "1":
    os.environ.setdefault("LSLAPICFG", str(Path(__file__).with_name("lsl_loopback.cfg")))

from rig.errors import RigError  # noqa: E402

__all__ = ["RigError"]
