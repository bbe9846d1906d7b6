"""Tracking subsystem: sensor interface (hal), sources, virtual patient, estimators."""
