"""The chaos test (issue 11): whole headless game sessions, simulated and over LSL loopback
with the device emulator as a separate process, each under a random schedule of sensor
faults, device restarts, stalls, foreign outlets and absurd values, checked against the
invariants every session must keep (``python main.py chaos``, docs/chaos.md).

A tool that drives whole game sessions through the command line, so it stands above the
game, in the entry layer beside ``main`` and ``bench``: ``schedule`` draws a run's plan,
``execute`` and ``emulator`` play it, ``invariants`` judges its outputs (pure functions),
``cli`` runs N of them and reports.
"""
