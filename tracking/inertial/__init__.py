"""inertial subsystem."""
