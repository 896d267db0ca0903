"""``python -m refgov`` and the ``refgov`` command: the command line, if its extra is installed."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Run the command line; without the ``cli`` extra, say so in one line (exit status 2)."""
    from refgov.extras import EXTRAS, available

    missing = [m for m in EXTRAS["cli"] if not available(m)]
    if missing:
        sys.stderr.write(
            f"refgov: error: the command line needs {', '.join(missing)}: pip install 'refgov[cli]'\n"
        )
        return 2
    from refgov.cli import main as cli_main
    from refgov.interrupts import finish_on_late_signal

    status = cli_main(argv)
    finish_on_late_signal(status)  # the job is done: a signal during shutdown changes nothing
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
