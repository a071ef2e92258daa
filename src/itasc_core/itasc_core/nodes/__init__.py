"""Executables of itasc_core (console scripts; see setup.py)."""
