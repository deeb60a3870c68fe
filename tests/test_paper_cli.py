"""python -m crane_env.paper as a command line: the shared output-folder guard and one-line errors
(checked before any case runs), and the package importable without torch and Stable-Baselines3."""

from __future__ import annotations

import subprocess
import sys

import pytest

from crane_env.paper.__main__ import main

PROG = "python -m crane_env.paper"


@pytest.mark.parametrize("case,needle", [
    ("out below a file", "is a file, not a folder"),
    ("out holds other files", "refusing to overwrite"),
    ("out is a file", "exists and is not a folder"),
    ("no doc to update", "no such file"),
])
def test_bad_output_is_one_line_exit_2_before_any_run(tmp_path, capsys, case, needle):
    (tmp_path / "afile").write_text("a file")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "mine.txt").write_text("mine")
    argv = {"out below a file": ["--out", str(tmp_path / "afile" / "sub")],
            "out holds other files": ["--out", str(tmp_path / "notes")],
            "out is a file": ["--out", str(tmp_path / "afile")],
            "no doc to update": ["--update-doc", str(tmp_path / "missing.md")]}[case]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main([*argv, "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{PROG}: error: ") and needle in lines[0], lines
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_the_paper_package_imports_without_torch_and_sb3():
    code = ("import sys; sys.modules['torch'] = None; sys.modules['stable_baselines3'] = None; "
            "import crane_env.paper, crane_env.paper.__main__; print(crane_env.paper.FIGURE_FILES['fig06'])")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "fig06_slewing_xi4.png"
