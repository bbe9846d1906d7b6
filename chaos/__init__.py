"""The chaos test (issue 11): whole headless game sessions, simulated and over LSL loopback
with the device emulator as a separate process, each under a random schedule of sensor
faults, device restarts, stalls, foreign outlets and absurd values, checked against the
invariants every session must keep (``python main.py chaos``, docs/chaos.md).

A tool that drives whole game sessions through the command line, so it stands above the
game, in the entry layer beside ``main`` and ``bench``: ``schedule`` draws a run's plan;
``execute`` (sim runs) and ``live`` (lsl runs, with ``emulator``) play it in processes
(``processes``); ``output`` is what a run leaves, ``invariants`` judges it (pure
functions); ``report`` words it; ``cli`` runs N of them.
"""
