"""game subsystem."""
