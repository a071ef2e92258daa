"""A user's own iTASC task, written with the public API only (see task.py)."""
