"""Ground truth of a simulated session as types and files: the cycle table, the end-effector
truth (``DIR/truth/``) and the optical-exoskeleton truth (``DIR/optical_truth/``). The
simulation computes it (``tracking.sim.truth``); sources, evaluation and game read it from here."""
