"""Exceptions that the CLI turns into one-line messages and exit codes."""


class InputError(ValueError):
    """Bad input from the user: a file, a value, an option. The CLI exits with code 1.

    The message is complete on its own and names the file or argument at fault.
    """
