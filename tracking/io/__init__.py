"""File input and output shared by every layer: TOML validation, CSV tables of numbers,
atomic writes and format/version headers. Imports nothing of tracking but itself."""
