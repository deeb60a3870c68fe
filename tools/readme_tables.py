"""Write the docs' generated blocks: README's environment table (from the task registry) and "Where
things are" (each folder with its modules), and docs/modules.md (every module of the package, the
benchmarks, the tools and the command lines, with the first line of its docstring).

    python tools/readme_tables.py            # rewrite the blocks
    python tools/readme_tables.py --check    # exit 1 if a block is stale (tests/test_readme.py runs it)

A block is the text between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MODULES = ROOT / "docs" / "modules.md"
#: the folders of "Where things are", in order, with what each holds
FOLDERS = (
    ("crane_env/physics", "the only place that knows mechanics; imports without gymnasium, torch or SB3"),
    ("crane_env/envs", "the Gymnasium environments, built from physics calls"),
    ("crane_env/envs/tasks", "the task families, one type each"),
    ("crane_env/envs/render", "what `render()` draws"),
    ("crane_env/control", "open-loop plans and their flight, shared by baselines, oracles and environments"),
    ("crane_env/paper", "the paper's reproduction (`python -m crane_env.paper`)"),
    ("crane_env/chart", "the rated capacity chart (`python -m crane_env.chart`)"),
    ("agents", "the library behind the command lines"),
    ("benchmarks", "speed measurements (`make bench`)"),
    ("tools", "one-off studies and generators"),
)
#: files of the repository root shown in the table
ROOT_FILES = ("train.py", "evaluate.py")


def first_line(path: Path) -> str:
    """The first sentence of a module's docstring, on one line (Markdown pipes escaped)."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    text = " ".join(doc.split("\n\n")[0].split())
    m = re.match(r"(.+?)\.(\s+[A-Z`*(]|$)", text)  # a sentence ends at a period before a capital
    return (m.group(1) if m else text).rstrip(":.").replace("|", "\\|")


def _modules(folder: str) -> list[Path]:
    return [p for p in sorted((ROOT / folder).glob("*.py"))
            if p.name != "__init__.py" and not (p.name.startswith("_") and p.name != "__main__.py")]


def folders_table() -> str:
    """README's "Where things are": a row a folder, its modules named."""
    rows = ["| folder | what | modules |", "|---|---|---|"]
    for folder, what in FOLDERS:
        names = ", ".join(f"`{p.stem}`" for p in _modules(folder))
        rows.append(f"| `{folder}/` | {what} | {names} |")
    rows.append(f"| `{'`, `'.join(ROOT_FILES)}` | the two command lines, thin over `agents/` | |")
    return "\n".join(rows)


def where_table() -> str:
    """docs/modules.md: every module with the first line of its docstring."""
    rows = ["| where | what |", "|---|---|"]
    for folder, what in FOLDERS:
        rows.append(f"| **`{folder}/`** | {what} |")
        for p in _modules(folder):
            rows.append(f"| `{p.relative_to(ROOT).as_posix()}` | {first_line(p)} |")
    for name in ROOT_FILES:
        rows.append(f"| `{name}` | {first_line(ROOT / name)} |")
    return "\n".join(rows)


def environments_table() -> str:
    sys.path.insert(0, str(ROOT))
    from crane_env.envs.registry import ENVIRONMENTS

    rows = ["| id | level | task |", "|---|---|---|"]
    for e in ENVIRONMENTS.values():
        if e.level == "manoeuvre":
            what = (f"`{e.step_id}` with one manoeuvre per episode: the six numbers of a luff-up / slew / luff-down "
                    "manoeuvre chosen from the crane at rest, flown in the compiled batch")
        else:
            what = e.task.summary
        rows.append(f"| `{e.id}` | {e.level} | {what} |")
    return "\n".join(rows)


#: the generated blocks of each file
BLOCKS = {README: {"environments": environments_table, "where": folders_table}, MODULES: {"modules": where_table}}


def render(text: str, blocks) -> str:
    for name, make in blocks.items():
        pattern = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"readme_tables: no block {name!r}")
        text = pattern.sub(lambda m, make=make: m.group(1) + make() + "\n" + m.group(2), text)
    return text


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args not in ([], ["--check"]):
        print("usage: python tools/readme_tables.py [--check]", file=sys.stderr)
        return 2
    stale = []
    for path, blocks in BLOCKS.items():
        text = path.read_text(encoding="utf-8")
        new = render(text, blocks)
        if new != text:
            stale.append(path.relative_to(ROOT).as_posix())
            if args != ["--check"]:
                path.write_text(new, encoding="utf-8")
    if stale and args == ["--check"]:
        print(f"readme_tables: the generated blocks of {', '.join(stale)} are stale; run python tools/readme_tables.py",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
