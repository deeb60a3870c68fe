"""The docs as reference: README's generated blocks current, README short, no run diary (dates, clock
times, issue numbers) in README or the package, every relative link resolving."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = [README, *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]
#: what a run diary leaves: a date, a clock-time range, an issue number
DIARY = re.compile(r"20\d\d-\d\d-\d\d|\b\d{1,2}:\d\d-\d{1,2}:\d\d\b|\bissue \d+")


def test_the_generated_blocks_are_current():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "readme_tables.py"), "--check"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr


def test_the_readme_is_short_and_names_the_two_commands():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    assert "make test" in text and "make demo" in text


def test_no_run_diary_in_the_readme_and_the_package():
    files = [README, *(ROOT / "crane_env").rglob("*.py"), *(ROOT / "agents").rglob("*.py"),
             *(ROOT / "agents").rglob("*.yml")]
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()[:80]}" for p in files
             for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if DIARY.search(line)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(doc):
    text = doc.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if re.match(r"[a-z]+://", target):
            continue
        assert (doc.parent / target).exists(), f"{doc.name}: {target}"
