"""The one exception type that the CLI turns into a one-line message and exit code 2."""


class XdroneError(Exception):
    """Bad input from the user (file, argument, model, log): reported in one line, never a traceback."""

    exit_code = 2
