"""geometry: the math and device descriptions the simulation and the estimators share
(rotations, rigid transforms, the camera model, the marker plate, the paper's arm frames,
the exoskeleton's links). Core layer: imports nothing from sim, the estimators, sources,
evaluation or game."""
