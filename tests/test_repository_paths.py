"""The repository stands alone: no tracked file mentions a path outside it.

Three kinds of mention are checked in every tracked text file:

- a Markdown file name (``something.md``, with or without folders) must name a tracked file, from
  the repository's root or from the mentioning file's folder, or be a file refgov writes
  (``report.md``);
- a relative path that climbs with ``../`` must stay inside the repository;
- an absolute path must be a system one (``/usr/bin/env``, ``/proc/self/status``, ...), never a
  folder of some machine.

This file itself is not scanned: its examples of bad mentions are deliberate.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path, PurePosixPath

import pytest

ROOT = Path(__file__).resolve().parents[1]
SELF = Path(__file__).resolve().relative_to(ROOT).as_posix()

#: Markdown files refgov writes at run time (not tracked).
WRITTEN_FILES = frozenset({"report.md", "robust.md", "compare.md"})
#: Absolute paths that name the operating system, not a project's files.
SYSTEM_PREFIXES = ("/usr/", "/bin/", "/proc/", "/dev/", "/etc/", "/sys/", "/tmp/")

_MARKDOWN = re.compile(r"(?<![\w/.\-])((?:[\w.\-]+/)*[\w\-][\w.\-]*\.md)\b")
_CLIMB = re.compile(r"(?<![\w.])((?:\.\./)+(?:[\w.\-]+/)*[\w.\-]*)")
_ABSOLUTE = re.compile(r"""(?:^|(?<=[\s"'`(=!]))(/[A-Za-z_][\w.\-]*(?:/[\w.\-]+)+)""", re.MULTILINE)


def _tracked_files() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], check=True,
                         capture_output=True).stdout
    return [name for name in out.decode("utf-8").split("\0") if name]


def _inside(path: PurePosixPath) -> bool:
    parts: list[str] = []
    for part in path.parts:
        if part == "..":
            if not parts:
                return False
            parts.pop()
        elif part not in (".", ""):
            parts.append(part)
    return True


def _normal(path: PurePosixPath) -> str:
    parts: list[str] = []
    for part in path.parts:
        if part == "..":
            parts.pop()
        elif part not in (".", ""):
            parts.append(part)
    return "/".join(parts)


def offenders() -> list[tuple[str, str]]:
    """``(file, mention)`` for every mention of a path outside the repository."""
    tracked = _tracked_files()
    known = set(tracked)
    found = []
    for name in tracked:
        if name == SELF:
            continue
        try:
            text = (ROOT / name).read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary or unreadable: nothing to mention
        folder = PurePosixPath(name).parent
        for token in _MARKDOWN.findall(text):
            here = folder / token
            if (token in known or (_inside(here) and _normal(here) in known)
                    or PurePosixPath(token).name in WRITTEN_FILES):
                continue
            found.append((name, token))
        for token in _CLIMB.findall(text):
            if not _inside(folder / token):
                found.append((name, token))
        for token in _ABSOLUTE.findall(text):
            if not token.startswith(SYSTEM_PREFIXES):
                found.append((name, token))
    return found


def test_the_checker_sees_each_kind_of_mention(tmp_path: Path) -> None:
    assert _MARKDOWN.findall("see docs/design.md section 3, README.md and (x/y.md)") == [
        "docs/design.md", "README.md", "x/y.md"]
    assert _MARKDOWN.findall("https://example.org/a/b.md") == []
    assert _CLIMB.findall('open("../../elsewhere/notes.txt")') == ["../../elsewhere/notes.txt"]
    assert not _inside(PurePosixPath("docs") / "../../x") and _inside(PurePosixPath("docs") / "../x")
    assert _ABSOLUTE.findall('open("/home/someone/a.json") and #!/usr/bin/env bash') == [
        "/home/someone/a.json", "/usr/bin/env"]
    assert _ABSOLUTE.findall("f'{name}/figures/path.png'") == []


def test_no_tracked_file_mentions_a_path_outside_the_repository() -> None:
    assert offenders() == []
