"""Errors that mean the user gave bad input, as opposed to bugs in Workface."""


class WorkfaceError(Exception):
    """A user-facing problem: the CLI prints its message on one line and exits with code 2."""
