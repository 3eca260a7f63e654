"""The documents live in the repository: no tracked file cites a path outside it, every cited
document exists, and the README's documents table lists every document in docs/."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

REPO_ROOT = Path(__file__).resolve().parents[2]
# This file names the forbidden forms to find them.
THIS_FILE = Path(__file__).resolve().relative_to(REPO_ROOT).as_posix()

# An absolute path into a machine's own trees (a developer's or a build machine's checkout).
MACHINE_PATH = re.compile(r"(?<![\w.~-])/(?:work|home|root|Users|mnt|tmp|srv|opt)/[^\s`'\")\]]*")
# A relative path that climbs: checked to stay inside the repository.
CLIMBING_PATH = re.compile(r"(?<![\w.-])(?:\.\./)+[\w.-][\w./-]*")
# A document named in upper case (README.md, FOO.md): must be the name of a tracked file.
UPPER_DOCUMENT = re.compile(r"\b[A-Z][A-Z0-9_]*\.md\b")
# A cited path to a document: must exist.
DOCUMENT_PATH = re.compile(r"(?<![\w./-])(?:[\w.-]+/)+[\w.-]+\.md\b")
# The design notes the repository's documents replaced, cited by their old names.
OLD_NOTES = re.compile(r"\b(?:ARCHITECTURE|MAVLINK_CONTRACT)\b|\bREFERENCE\.md\b")


def _tracked() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO_ROOT, capture_output=True, check=True
    ).stdout
    return [p for p in out.decode().split("\0") if p and (REPO_ROOT / p).is_file()]


def _text(path: str) -> str | None:
    data = (REPO_ROOT / path).read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _inside(path: str, cited: str) -> Path | None:
    """Where a relative citation in file `path` points, if inside the repository."""
    # normpath, not resolve(): a link inside the repository (.venv/bin/python) stays inside.
    target = Path(os.path.normpath((REPO_ROOT / path).parent / cited))
    return target if target.is_relative_to(REPO_ROOT) else None


def citations_outside(path: str, text: str, tracked: set[str]) -> list[str]:
    """What in one file's text points outside the repository (or at a document that is not in
    it), as 'path:line: cited'."""
    names = {Path(p).name for p in tracked}
    found = []
    for lineno, line in enumerate(text.splitlines(), 1):
        where = f"{path}:{lineno}"
        found += [f"{where}: {m.group(0)}" for m in MACHINE_PATH.finditer(line)]
        found += [f"{where}: {m.group(0)}" for m in OLD_NOTES.finditer(line)]
        climbing_out = {
            m.group(0) for m in CLIMBING_PATH.finditer(line) if not _inside(path, m.group(0))
        }
        found += [f"{where}: {c}" for c in sorted(climbing_out)]
        found += [
            f"{where}: {m.group(0)}"
            for m in UPPER_DOCUMENT.finditer(line)
            if m.group(0) not in names
        ]
        for m in DOCUMENT_PATH.finditer(line):
            cited = m.group(0)
            if cited in climbing_out:
                continue
            from_root = (REPO_ROOT / cited).resolve().relative_to(REPO_ROOT).as_posix()
            from_file = _inside(path, cited)
            here = from_file.relative_to(REPO_ROOT).as_posix() if from_file else None
            if from_root not in tracked and here not in tracked:
                found.append(f"{where}: {cited} (no such document)")
    return found


def test_no_tracked_file_cites_a_path_outside_the_repository() -> None:
    tracked = set(_tracked())
    found = []
    for path in sorted(tracked - {THIS_FILE}):
        text = _text(path)
        if text is not None:
            found += citations_outside(path, text, tracked)
    assert not found, "\n".join(found)


def test_the_checker_finds_each_kind_of_outside_citation() -> None:
    tracked = {"README.md", "docs/architecture.md"}
    text = "\n".join(
        [
            "see /work/shared/notes.md",
            "as ../../shared/x.md says",
            "the contract (" + "MAVLINK" + "_CONTRACT.md)",
            "NOTES.md, docs/missing.md",
            "fine: README.md, docs/architecture.md, ./docs/architecture.md",
        ]
    )
    found = citations_outside("autopilot/x.py", text, tracked)
    assert found == [
        "autopilot/x.py:1: /work/shared/notes.md",
        "autopilot/x.py:2: ../../shared/x.md",
        "autopilot/x.py:3: MAVLINK" + "_CONTRACT",
        "autopilot/x.py:3: MAVLINK" + "_CONTRACT.md",
        "autopilot/x.py:4: NOTES.md",
        "autopilot/x.py:4: docs/missing.md (no such document)",
    ]


def test_the_readme_lists_every_document() -> None:
    readme = (REPO_ROOT / "README.md").read_text(encoding="utf-8")
    table = readme.split("## Documents", 1)[1].split("\n## ", 1)[0]
    missing = [
        p.relative_to(REPO_ROOT).as_posix()
        for p in sorted((REPO_ROOT / "docs").glob("*.md"))
        if f"`{p.relative_to(REPO_ROOT).as_posix()}`" not in table
    ]
    assert not missing, f"README's documents table lacks {missing}"
