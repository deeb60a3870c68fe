"""The command lines' plumbing, written once: one user-error type, atomic writes, the output-folder
guard and the error/interrupt handling of a ``main``.

Standard library only, so that ``python -m crane_env.paper`` (which must import without torch and
Stable-Baselines3) and the scripts over ``agents`` (re-exported by ``agents.io``) share it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

#: exit status of a command line on bad input (argparse's), and after Ctrl-C (128 + SIGINT)
EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """A problem with the user's input: printed as one line, exit status 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose errors (an unknown option, an invalid int, a missing argument, and
    ``parser.error(...)``) are one line on stderr, ``PROG: error: ...``, and exit status 2, like
    the commands' other bad input (argparse itself prints the whole usage first)."""

    def error(self, message: str):
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _tmp_name(path: Path) -> Path:
    # the suffix is kept: matplotlib and SB3 choose the format from it
    return path.with_name(f".tmp-{os.getpid()}-{path.name}")


def atomic_save(save: Callable[[str], object], path: Path) -> Path:
    """``save(tmp)`` to a temporary name beside ``path``, then rename it to ``path``: a reader never
    sees a half-written file. SB3's ``model.save`` may append ``.zip`` to the name; that is handled."""
    path = Path(path)
    tmp = _tmp_name(path)
    try:
        save(str(tmp))
        written = tmp if tmp.exists() else tmp.with_name(tmp.name + ".zip")
        os.replace(written, path)
    finally:
        for p in (tmp, tmp.with_name(tmp.name + ".zip")):
            if p.exists():
                p.unlink()
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_save(lambda p: Path(p).write_text(text, encoding="utf-8"), path)


def check_out_dir(out: Path, flag: str = "--out", refuse: Callable[[Path], str | None] | None = None) -> None:
    """Refuse an output folder before any work: ``out`` must be new, an empty folder, or a non-empty
    folder for which ``refuse(out)`` returns None (e.g. a previous report of the same command); a
    string from ``refuse`` is the reason given to the user. A path below a file (``afile/sub``) or
    an unwritable parent is refused too, so that nothing fails after the work is done."""
    out = Path(out)
    if out.exists():
        if not out.is_dir():
            raise UserError(f"{flag} {out} exists and is not a folder")
        if any(out.iterdir()) and refuse is not None:
            reason = refuse(out)
            if reason:
                raise UserError(reason)
        if not os.access(out, os.W_OK | os.X_OK):
            raise UserError(f"{flag} {out}: the folder is not writable")
        check_writable(out, flag)
        return
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{flag} {out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {out}: cannot create it ({parent} is not writable)")
    check_writable(out, flag)


def check_writable(out: Path, flag: str = "--out") -> None:
    """Create ``out`` (with its missing parents) and a temporary file in it, then remove all of
    that: permissions alone do not tell (root, read-only or virtual file systems such as /proc)."""
    missing = []
    p = out
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    created: list[Path] = []
    try:
        for d in reversed(missing):
            d.mkdir()
            created.append(d)
        fd, name = tempfile.mkstemp(prefix=".write-check-", dir=out)
        os.close(fd)
        os.unlink(name)
    except OSError as e:
        raise UserError(f"{flag} {out}: cannot write there ({e.strerror or e})") from None
    finally:
        for d in reversed(created):
            try:
                d.rmdir()
            except OSError:
                pass


def check_report_folder(out: Path, files, index: str, marker: str, what: str = "report", flag: str = "--out") -> None:
    """:func:`check_out_dir` for a command that writes the fixed set of file names ``files`` into a
    folder: a non-empty folder is accepted only when it holds nothing else and its ``index`` file
    carries ``marker`` (a previous ``what`` of the same command, which is then overwritten)."""
    files = set(files)

    def refuse(out: Path) -> str | None:
        entries = sorted(os.listdir(out))
        foreign = [e for e in entries if e not in files]
        index_file = out / index
        is_report = index_file.is_file() and marker in index_file.read_text(encoding="utf-8", errors="replace")
        if foreign or not is_report:
            detail = f"e.g. {foreign[0]!r}" if foreign else f"no {index} written by this command"
            return (f"{flag} {out}: refusing to overwrite a non-empty directory that is not a previous {what} "
                    f"({detail}); choose an empty or new directory")
        return None

    check_out_dir(out, flag, refuse)


def command_line(prog: str, argv=None) -> str:
    """The command as it was given, for a report: ``prog`` and its arguments (``argv``, or
    ``sys.argv[1:]`` when None), each quoted for a shell."""
    return " ".join([prog] + [shlex.quote(a) for a in (sys.argv[1:] if argv is None else list(argv))])


def run_main(prog: str, body: Callable[[], object], interrupted: str | Callable[[], str] = "interrupted") -> int:
    """Run a command's ``body``: a UserError is one line on stderr and exit status 2, Ctrl-C one
    line (``interrupted``, or what it returns when it is a function) and exit status 130; any
    other exception is a bug and keeps its traceback. Returns the exit status (0 on success)."""
    try:
        body()
        return 0
    except UserError as e:
        print(f"{prog}: error: {' '.join(str(e).split())}", file=sys.stderr)  # one line, whatever it quotes
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        text = interrupted() if callable(interrupted) else interrupted
        print(f"{prog}: {text}", file=sys.stderr)
        return EXIT_INTERRUPTED
