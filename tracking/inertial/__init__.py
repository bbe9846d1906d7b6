"""Inertial-robotic tracking (Passon, Schauer, Seel 2020): one magnetometer-free IMU on the
upper arm plus the end-effector robot's elbow position.

orientation (VQF 6-D), joint_acceleration (Eq. 1-2), heading (Eq. 3-8 and the window
logic; PUBLISHED and DEFAULT parameters), arm (Eq. 9-12), tracker (the online tracker),
reanchor (the orientation after an IMU gap), slack (rope-slack detection), clock (stray
time stamps vs clock jumps), buffer (ring buffers), synthetic (an analytic arm for tests),
bench (speed figures).
See docs/inertial.md.
"""
