"""optical subsystem."""
