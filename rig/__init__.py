"""The lab rig side of ErrP Lab: uploading sessions to the platform (and, later, live
observation sessions with BrainFlow / LSL and online decoding)."""
