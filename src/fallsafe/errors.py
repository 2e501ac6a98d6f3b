"""The one exception type for a user's mistake: bad config, argument, file or checkpoint."""


class FallsafeError(ValueError):
    """A problem in what the user gave us. The CLI prints its message on one line, exit 2."""
