"""The lab rig side of ErrP Lab: live observation sessions (display, markers to BrainFlow /
LSL / OpenViBE, acquisition from BrainFlow boards or LSL, continuous recording), a virtual
subject for machines without an amplifier, and uploads to the platform. See rig/README.md."""

from rig.errors import RigError

__all__ = ["RigError"]
