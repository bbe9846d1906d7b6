"""Exports of a game session folder to the exchange formats of other labs' tools:
C3D (``c3d.py``, biomechanics) and a BIDS motion dataset (``bids.py``); both read the
session through ``session_data.load_session_data`` (docs/exchange-formats.md)."""
