"""sources subsystem."""
