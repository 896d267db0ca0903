"""``python -m refgov`` and the ``refgov`` command: the command line, if its extra is installed."""

from __future__ import annotations

import sys
from typing import NoReturn


def main(argv: list[str] | None = None) -> int:
    """Run the command line; without the ``cli`` extra, say so in one line (exit status 2).

    SIGINT and SIGTERM are handled from here on, before the command line's (slow) imports, so an
    interruption at any moment gives one line and status 130 or 143 (:mod:`refgov.base.interrupts`).
    """
    from refgov.base.interrupts import handle_interrupts, interruption_behind

    try:
        with handle_interrupts():
            return _run(argv)
    except BaseException as exc:  # during the imports; the command line handles its own
        interrupted = interruption_behind(exc)
        if interrupted is None:
            raise
        sys.stderr.write(f"refgov: {interrupted.message()}\n")
        return interrupted.exit_status


def script() -> NoReturn:
    """The ``refgov`` command: :func:`main`, then :func:`refgov.base.interrupts.exit_process` (the job
    is done: a signal while the interpreter shuts down changes nothing)."""
    from refgov.base.interrupts import exit_process

    exit_process(main())


def _run(argv: list[str] | None) -> int:
    from refgov.base.threads import single_blas_thread_by_default

    single_blas_thread_by_default()  # before NumPy loads (refgov.base.threads says why)
    from refgov.base.extras import EXTRAS, available

    missing = [m for m in EXTRAS["cli"] if not available(m)]
    if missing:
        sys.stderr.write(
            f"refgov: error: the command line needs {', '.join(missing)}: pip install 'refgov[cli]'\n"
        )
        return 2
    from refgov.cli import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":  # pragma: no cover
    script()
