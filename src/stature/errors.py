"""The one exception type for a user's mistake: the CLI prints its message on one line and exits 2,
the web app answers 4xx (or fails the job) with it. Anything else is a bug and keeps its traceback."""


class UserError(Exception):
    """Bad input from the user (file, option, video content). ``str(err)`` is one plain line."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
