"""Recorded human motion for the virtual patient: marker files in, ``PatientMotion`` out.

``trajectories`` reads and writes marker files (Vicon Nexus CSV, OpenSim TRC, C3D),
``marker_map`` says which markers are which body part, ``segments`` rebuilds landmarks
through rigid clusters and bridges gaps, ``recorded_motion`` turns a sequence of trials into
the kinematics contract of ``tracking.sim.kinematics`` (docs/real-motion.md).
"""
