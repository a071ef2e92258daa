"""Every reference in the repository's code, config and docs points at a file of the repository: none at
documents outside it, at numbered issues of a tracker, or at a path of a particular machine."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUFFIXES = (".py", ".yaml", ".yml", ".md", ".sh", ".toml", ".cfg", ".xml", ".txt")
# built from pieces so that this file does not match itself
FORBIDDEN = re.compile("|".join([
    "shar" + r"ed/", r"\bDESIGN" + r"\.md", r"\bTASK" + r"\.md", r"DEVELOPERS" + r"\.md", r"ROS_" + "NOTES",
    r"\b[Ii]ssue" + r" [0-9]", r"/wor" + r"k/", r"/ho" + r"me/[a-z]",
]))


def _tracked_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / f for f in out.splitlines() if f.endswith(SUFFIXES) or Path(f).name == "Makefile"]


def test_no_reference_outside_the_repository() -> None:
    hits = []
    for path in _tracked_files():
        if not path.is_file():
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    assert not hits, "references outside the repository:\n" + "\n".join(hits)


def test_docs_links_resolve() -> None:
    """Relative links in README.md and docs/*.md name files that exist."""
    link = re.compile(r"\]\(([^)#:]+)(#[^)]*)?\)")
    missing = []
    for page in [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]:
        if not page.is_file():
            continue
        for target, _ in link.findall(page.read_text(encoding="utf-8")):
            if not (page.parent / target).exists():
                missing.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not missing, "\n".join(missing)
