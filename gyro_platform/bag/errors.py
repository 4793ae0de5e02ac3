"""The error every bag reader raises: its ``str`` is one line."""


class BagReadError(ValueError):
    """The input is missing, not a bag, corrupt or truncated; ``str`` is one line."""
