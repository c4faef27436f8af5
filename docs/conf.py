"""Sphinx configuration of the smgym manual (``make docs``: warnings are errors)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("MPLBACKEND", "Agg")

import smgym  # noqa: E402

project = "smgym"
author = "the smgym developers"
copyright = "2026, the smgym developers"
release = version = smgym.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False

# the examples gallery: every script of examples/ runs when the site builds (its output and figures on its page)
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": "examples",
    "filename_pattern": r"\.py$",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
}

html_theme = "furo"
html_title = f"smgym {release}"


def _plain_bars(app, what, name, obj, options, lines):
    """The docstrings write norms and absolute values as |x|; reST would read them as substitutions."""
    for i, line in enumerate(lines):
        bare = line.strip()
        if "|" in bare and not bare.startswith("+-") and not (bare.startswith("|") and bare.endswith("|")):
            lines[i] = line.replace("|", r"\|")


def _generate(app):
    import generate

    generate.write_all()


def setup(app):
    app.connect("builder-inited", _generate)
    app.connect("autodoc-process-docstring", _plain_bars)
