"""Errors a user fixes from their message alone (a config key, a file): the CLI prints them as one line, without a
traceback; ``HYDRA_FULL_ERROR=1`` shows the traceback."""


class UserError(Exception):
    """Raised for a bad config value or key, or a missing or damaged file, with a message that names it."""
