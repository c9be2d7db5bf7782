"""The two ways a command fails, mapped to exit codes by ``api.cli.main``."""


class UsageError(Exception):
    """Bad input from the user: exit 2."""


class CliError(Exception):
    """The work failed, or a service answered an error: exit 1."""
