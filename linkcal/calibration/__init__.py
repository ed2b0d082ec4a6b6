"""Calibration: the bounded least-squares fit and its uncertainties, and calibrate-and-verify (thesis chapter 7)."""
