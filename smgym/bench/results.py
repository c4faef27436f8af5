"""``results.jsonl``: one line per finished episode (``run_episode``'s line plus provenance), appended as results
arrive, so that an interrupted run keeps what it finished and ``--resume`` continues from there."""

from __future__ import annotations

import datetime
import json
import platform
import subprocess
from pathlib import Path

import smgym

FILE = "results.jsonl"


def provenance() -> dict:
    """What made a line: the smgym version, the git revision of its source tree (with ``-dirty`` for local changes,
    None outside a checkout), the host and the Python version."""
    root = Path(smgym.__file__).resolve().parents[1]
    rev = None
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip() or None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        if rev and dirty:
            rev += "-dirty"
    except (OSError, subprocess.SubprocessError):
        pass
    return {"smgym": smgym.__version__, "git": rev, "host": platform.node(), "python": platform.python_version()}


def read(path: Path) -> dict[str, dict]:
    """The lines of a results file by key (a later line for the same key wins); {} when there is no file. A torn
    last line (a run killed while writing) is skipped."""
    lines: dict[str, dict] = {}
    if not path.is_file():
        return lines
    with open(path) as fh:
        for n, text in enumerate(fh, 1):
            if not text.strip():
                continue
            try:
                line = json.loads(text)
            except json.JSONDecodeError:
                continue  # the torn tail of an interrupted write
            if not isinstance(line, dict) or "key" not in line:
                raise ValueError(f"{path}:{n}: not a result line (no key)")
            lines[line["key"]] = line
    return lines


def finished(lines: dict[str, dict]) -> set[str]:
    """Keys of the episodes that ran to the end (lines without an error)."""
    return {k for k, v in lines.items() if "error" not in v}


class Writer:
    """Appends result lines to ``path``, each stamped with ``provenance`` and the time, flushed at once."""

    def __init__(self, path: Path, spec_name: str):
        self.path = path
        self.stamp = {"spec": spec_name, **provenance()}
        self._fh = None  # opened at the first line: a run that fails its check leaves no file

    def write(self, line: dict) -> None:
        if self._fh is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            p = self.path
            torn = p.is_file() and p.stat().st_size > 0 and not p.read_bytes().endswith(b"\n")
            self._fh = open(p, "a")
            if torn:  # end the torn line of an interrupted write, so that the next line stands alone
                self._fh.write("\n")
        now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        self._fh.write(json.dumps({**line, **self.stamp, "finished": now}) + "\n")
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()

    def __enter__(self) -> Writer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
