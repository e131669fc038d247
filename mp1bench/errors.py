"""The one error type for the user's mistakes (bad name, bad value, missing or corrupt file)."""


class UserError(Exception):
    """A mistake the user can fix; `cli.py` prints it as one line and exits with status 2."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))
