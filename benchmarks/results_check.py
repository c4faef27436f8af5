"""Which committed results are stale: made from a revision older than the last change to the code they measure.

    python benchmarks/results_check.py            # every entry of benchmarks/provenance.toml; exit 1 if any is stale
    python benchmarks/results_check.py --stamp benchmarks/results/vector_speed.md   # just remade: record HEAD

``benchmarks/provenance.toml`` holds one ``[[result]]`` per committed results file or group: its ``files``, the
``command`` that makes them, the paths it ``measures`` and the smgym ``version``, git ``revision`` and ``date`` it
was made from. An entry is stale when a commit after its revision changed one of its measured paths; the check
names those commits and paths. A results file under ``benchmarks/results`` or ``baselines/scores`` that no entry
lists is an error too.
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "benchmarks" / "provenance.toml"
RESULT_DIRS = ("benchmarks/results", "baselines/scores")


def git(*args: str, root: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True).stdout.strip()


def load(path: Path = MANIFEST) -> list[dict]:
    """The manifest's entries, each checked to have its keys."""
    entries = tomllib.loads(path.read_text())["result"]
    for e in entries:
        missing = {"title", "files", "command", "measures", "version", "revision", "date"} - set(e)
        if missing:
            raise ValueError(f"{path}: the entry {e.get('title', e.get('files'))!r} lacks {sorted(missing)}")
    return entries


def changes_since(revision: str, paths: list[str], root: Path = ROOT) -> list[tuple[str, str, list[str]]]:
    """The commits after ``revision`` that changed any of ``paths``: (short hash, date, changed paths)."""
    log = git("log", "--format=@%h %cs", "--name-only", f"{revision}..HEAD", "--", *paths, root=root)
    out: list[tuple[str, str, list[str]]] = []
    for line in log.splitlines():
        if line.startswith("@"):
            h, d = line[1:].split()
            out.append((h, d, []))
        elif line and out:
            out[-1][2].append(line)
    return out


def check(entries: list[dict], root: Path = ROOT) -> tuple[list[dict], list[str]]:
    """Each entry with ``stale`` (the commits since its revision that changed what it measures) and the results
    files (tracked under ``RESULT_DIRS`` of the repository ``root``) that no entry lists."""
    listed = {f for e in entries for f in e["files"]}
    tracked = git("ls-files", *RESULT_DIRS, root=root).splitlines()
    unlisted = [f for f in tracked if not any(f == x or f.startswith(x.rstrip("/") + "/") for x in listed)]
    report = [dict(e, stale=changes_since(e["revision"], e["measures"], root)) for e in entries]
    return report, unlisted


def table(report: list[dict]) -> str:
    """A Markdown table of the report: what, files, command, version, revision, date, fresh or stale."""
    rows = ["| results | files | made by | smgym | revision | date | status |", "|---|---|---|---|---|---|---|"]
    for e in report:
        status = "fresh" if not e["stale"] else (f"stale: {len(e['stale'])} later commits changed "
                                                 f"{len({p for c in e['stale'] for p in c[2]})} measured files")
        files = "<br>".join(f"`{f}`" for f in e["files"])
        rows.append(f"| {e['title']} | {files} | `{e['command']}` | {e['version']} | {e['revision'][:7]} | "
                    f"{e['date']} | {status} |")
    return "\n".join(rows) + "\n"


def stamp(files: list[str], path: Path = MANIFEST) -> None:
    """Record the entries holding ``files`` as made from HEAD now (version, revision, date rewritten in place)."""
    import smgym

    head, today = git("rev-parse", "HEAD"), datetime.date.today().isoformat()
    text = path.read_text()
    entries = load(path)
    for f in files:
        hits = [e for e in entries if f in e["files"]]
        if not hits:
            raise SystemExit(f"{f}: no entry of {path} lists it")
        for e in hits:
            block = text[text.index(f'title = "{e["title"]}"'):]
            end = block.find("[[result]]")
            old = block if end < 0 else block[:end]
            new = (old.replace(f'revision = "{e["revision"]}"', f'revision = "{head}"')
                      .replace(f'date = "{e["date"]}"', f'date = "{today}"')
                      .replace(f'version = "{e["version"]}"', f'version = "{smgym.__version__}"'))
            text = text.replace(old, new)
    path.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stamp", nargs="+", metavar="FILE", help="record these files as just made from HEAD")
    args = ap.parse_args()
    if args.stamp:
        stamp(args.stamp)
        return
    report, unlisted = check(load())
    stale = [e for e in report if e["stale"]]
    for e in stale:
        commits = ", ".join(f"{h} ({d})" for h, d, _ in e["stale"][:5]) + (" ..." if len(e["stale"]) > 5 else "")
        paths = sorted({p for c in e["stale"] for p in c[2]})
        print(f"STALE {e['title']}: {', '.join(e['files'])}\n    made at {e['revision'][:7]} ({e['date']}); "
              f"changed since by {commits}\n    in {', '.join(paths[:8])}{' ...' if len(paths) > 8 else ''}")
    for f in unlisted:
        print(f"UNLISTED {f}: no entry of {MANIFEST.relative_to(ROOT)} says what made it")
    print(f"{len(report) - len(stale)} of {len(report)} results fresh, {len(stale)} stale, {len(unlisted)} unlisted")
    sys.exit(1 if stale or unlisted else 0)


if __name__ == "__main__":
    main()
