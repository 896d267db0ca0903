"""Sphinx configuration of refgov's API reference (``make docs``; issue 22)."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent / "src"), str(HERE / "_ext")]

from refgov.base.version import __version__  # noqa: E402

project = "refgov"
author = "refgov contributors"
copyright = "refgov contributors"  # noqa: A001 - Sphinx's name
release = version = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "numpydoc",
    "runscript",
]
templates_path = ["_templates"]
# No intersphinx: the build must pass offline, and -W would fail on an unreachable inventory.
exclude_patterns = ["_build", "*.md"]  # the design notes stay Markdown, read on GitHub
source_suffix = {".rst": "restructuredtext"}

# Each object documented once, at the module that defines it: packages re-export names, and a
# second description would be a duplicate and make every cross-reference ambiguous.
autosummary_generate = True
autosummary_imported_members = False
autosummary_ignore_module_all = True
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc Parameters sections carry the types

numpydoc_show_class_members = False  # autosummary's class template lists them
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path: list[str] = []


def _plain_cli_help(app, what, name, obj, options, lines):  # noqa: ANN001, ARG001 - Sphinx's hook
    """The command line's docstrings are its ``--help`` text, plain text rather than reST: a
    ``*`` there (``figures/*.png``) is a character, not emphasis."""
    if name == "refgov.cli" or name.startswith("refgov.cli."):
        lines[:] = [line.replace("*", r"\*") for line in lines]


def setup(app):  # noqa: ANN001, ANN201 - the Sphinx entry point
    app.connect("autodoc-process-docstring", _plain_cli_help)
