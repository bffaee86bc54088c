"""Exceptions that the CLI turns into one-line messages and exit codes."""


class InputError(ValueError):
    """Bad input from the user: a file, a value, an option. The CLI exits with code 1.

    The message is complete on its own and names the file or argument at fault.
    """


class LeftoverWarning(UserWarning):
    """Files that a run killed hard left behind were found and removed (``cchsal._leftovers``).

    The CLI prints it as one ``cchsal: warning:`` line.
    """
