"""Errors a user can fix: the ``mono3d`` command prints them as one line and exits non-zero."""


class UserError(Exception):
    """Bad input from the user (a path, a topic, a parameter): shown as one line, no traceback."""
