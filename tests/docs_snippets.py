"""The code blocks of README.md and docs/*.md, as the docs-snippet tests run them.

A fenced block tagged ``python`` is a program: the tests run it, as shown, with
the installed package in a fresh folder.  A block tagged ``sh`` holds command
lines: each ``rotplate ...`` line is parsed by the real command-line parser
(its options and choices must exist), and the concrete ones (no ``[``, ``|``
or upper-case placeholders such as ``SCENE``) are run unless they are long.

A block is left out only by a marker on the line before it,
``<!-- docs-test: skip (why) -->``; the reason is part of the docs.
"""
from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

_FENCE = re.compile(r"^```(\w*)\s*$")
_SKIP = re.compile(r"^<!--\s*docs-test:\s*skip\s*\((.+)\)\s*-->\s*$")
#: Upper-case words that stand for a value the reader supplies.
_PLACEHOLDER = re.compile(r"\b[A-Z][A-Z0-9_]*(?:\.[a-z]+)?\b")
#: Command lines that take minutes (the studies at full size): parsed, not run.
LONG = ("rotplate paper", "rotplate cost", "rotplate sweep", "make ")


@dataclass(frozen=True)
class Block:
    """One fenced code block: where it is, its language, its text, and the
    reason it is skipped (None: it is run)."""

    page: str
    line: int
    lang: str
    text: str
    skip: str | None

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def blocks(pages=PAGES) -> list[Block]:
    """Every fenced block of the pages, in order."""
    out = []
    for page in pages:
        lines = page.read_text().splitlines()
        i = 0
        while i < len(lines):
            m = _FENCE.match(lines[i])
            if not m:
                i += 1
                continue
            start, lang = i, m.group(1)
            j = i + 1
            while j < len(lines) and not _FENCE.match(lines[j]):
                j += 1
            skip = _SKIP.match(lines[start - 1]) if start else None
            out.append(Block(str(page.relative_to(ROOT)), start + 1, lang, "\n".join(lines[start + 1:j]),
                             skip.group(1) if skip else None))
            i = j + 1
    return out


def python_blocks() -> list[Block]:
    return [b for b in blocks() if b.lang == "python"]


def command_lines() -> list[tuple[Block, str]]:
    """``(block, line)`` of every ``rotplate`` command in the ``sh`` blocks, comments stripped."""
    out = []
    for b in blocks():
        if b.lang != "sh":
            continue
        for line in b.text.splitlines():
            cmd = line.split("  #")[0].split(" # ")[0].strip()
            if cmd.startswith("rotplate"):
                out.append((b, cmd))
    return out


def is_concrete(cmd: str) -> bool:
    """A command a reader can type as it is (no synopsis brackets or placeholders)."""
    words = cmd.replace("--", " ").split()
    return "[" not in cmd and "|" not in cmd and "..." not in cmd and not any(
        _PLACEHOLDER.fullmatch(w) for w in words[1:])


def is_long(cmd: str) -> bool:
    return cmd.startswith(LONG)


def argv(cmd: str) -> list[str]:
    return shlex.split(cmd)[1:]
