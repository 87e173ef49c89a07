"""The one exception type every stage raises for bad input.

The CLI turns it into a one-paragraph message and a non-zero exit; the API
user can catch it. A message says *which file*, *what is wrong* and *what to
do*.
"""
from __future__ import annotations

import os

#: Exit statuses of the ``iblkit`` command (docs/cli.md).
EXIT_OK = 0
EXIT_FAILURE = 1          # an unexpected error: a bug, please report it
EXIT_BAD_INPUT = 2        # bad input or flags; nothing was written
EXIT_WRONG_RESULT = 3     # the input is readable but the result would be wrong (refused)
EXIT_INTERRUPTED = 130    # SIGINT (Ctrl-C); SIGTERM gives 143, SIGHUP 129 (128 + signal number)


class IblkitError(Exception):
    """Bad input or an impossible request, with a message meant for a person.

    Parameters
    ----------
    message : what is wrong.
    path : the file (or key) concerned, if any.
    hint : what the user can do about it.
    exit_code : the CLI's exit status (2 = bad input, 3 = result would be wrong).
    """

    def __init__(self, message: str, *, path: str | os.PathLike | None = None,
                 hint: str | None = None, exit_code: int = 2):
        self.message = message
        self.path = os.fspath(path) if path is not None else None
        self.hint = hint
        self.exit_code = exit_code
        super().__init__(self.__str__())

    def to_dict(self) -> dict:
        """The ``--json`` error object's body: file, message, hint, exit_code."""
        return {"file": self.path, "message": self.message, "hint": self.hint, "exit_code": self.exit_code}

    def __str__(self) -> str:
        text = f"{self.path}: {self.message}" if self.path else self.message
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text
