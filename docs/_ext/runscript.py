"""``.. runscript:: path``: run an example script during the build, show its code and its output.

A local directive rather than sphinx-gallery: the gallery would impose its layout on
``examples/`` (its README.txt, its ``# %%`` cells, its generated pages and thumbnails), which are
plain scripts that tests/test_examples.py runs as they are. This runs the script with the
Python that runs Sphinx, from the repository root, fails the build when it exits non-zero (a
broken example is a broken page), and shows the source and the stdout as two literal blocks.
The path is relative to the repository root; extra arguments follow it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from docutils import nodes
from sphinx.errors import ExtensionError
from sphinx.util.docutils import SphinxDirective

ROOT = Path(__file__).resolve().parents[2]


class RunScript(SphinxDirective):
    required_arguments = 1
    optional_arguments = 8

    def run(self) -> list[nodes.Node]:
        script = ROOT / self.arguments[0]
        if not script.is_file():
            raise ExtensionError(f"runscript: no such script {script}")
        self.env.note_dependency(str(script))
        env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": os.pathsep.join(
            [str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
        proc = subprocess.run([sys.executable, str(script), *self.arguments[1:]], cwd=ROOT,
                              env=env, capture_output=True, text=True, timeout=1200, check=False)
        if proc.returncode != 0:
            raise ExtensionError(f"runscript: {self.arguments[0]} exited with {proc.returncode}:\n"
                                 f"{proc.stderr[-3000:]}")
        code = nodes.literal_block(text=script.read_text(), language="python")
        output = nodes.literal_block(text=proc.stdout.rstrip() or "(no output)", language="text")
        caption = nodes.paragraph(text=f"Output of python {' '.join(self.arguments)}:")
        return [code, caption, output]


def setup(app):  # noqa: ANN001, ANN201 - the Sphinx extension entry point
    app.add_directive("runscript", RunScript)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
