"""The one error type for malformed mission and parameter files, and reading one."""

from __future__ import annotations

from pathlib import Path


class FileFormatError(ValueError):
    """A file that does not follow its format. The message names the file and line or field."""

    def __init__(self, path: str, where: str, problem: str) -> None:
        super().__init__(f"{path}: {where}: {problem}")
        self.path, self.where, self.problem = path, where, problem


def read_text(path: Path) -> str:
    """The file's text (UTF-8); FileFormatError naming the file when it cannot be read."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(str(path), "file", f"cannot read: {exc}") from exc
