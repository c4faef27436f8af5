"""The cache of generated URDFs (a parametric model's, or a URDF with [robot] inertials replaced): one file per
content in $XDG_CACHE_HOME/smgym/urdf (default ~/.cache), else in the temporary folder."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from .errors import ScenarioError


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "smgym" / "urdf"


def cached_urdf(stem: str, text: str) -> Path:
    """A URDF written once per content into the cache (or the temporary folder): its path."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    for folder in (cache_dir(), Path(tempfile.gettempdir()) / "smgym-urdf"):
        out = folder / f"{stem}-{digest}.urdf"
        try:
            if not out.is_file():
                out.parent.mkdir(parents=True, exist_ok=True)
                tmp = out.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(text)
                tmp.replace(out)  # atomic: parallel workers never see half a file
            return out
        except OSError:
            continue  # a read-only cache: try the temporary folder
    raise ScenarioError(f"cannot write the generated URDF {stem} ({cache_dir()} and {tempfile.gettempdir()} are "
                        "not writable)")
