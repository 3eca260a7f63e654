"""The one error type for malformed mission and parameter files."""

from __future__ import annotations


class FileFormatError(ValueError):
    """A file that does not follow its format. The message names the file and line or field."""

    def __init__(self, path: str, where: str, problem: str) -> None:
        super().__init__(f"{path}: {where}: {problem}")
        self.path, self.where, self.problem = path, where, problem
