"""Ctrl-C and SIGTERM: one line, exit status 130 or 143, and nothing half-written.

A command-line job runs inside :func:`handle_interrupts`: SIGINT and SIGTERM then raise
:class:`Interrupted` in the main thread wherever it is (a flight, a set design, a sweep waiting on
its workers), the job unwinds through its ``finally`` and ``except BaseException`` blocks (each
output folder rolls back its staged files, :func:`refgov.io.results.staged_outputs`), and
:func:`refgov.cli.main` prints :meth:`Interrupted.message` and returns
:attr:`Interrupted.exit_status` (128 + the signal number, the shell's convention).

Two helpers keep the unwinding clean:

- :func:`deferred` is a critical section: a signal that arrives inside it is held and raised
  when the section ends, so a rename that publishes a file, or the line a journal appends, is
  never cut in two. Outside :func:`handle_interrupts` (a library caller) it holds the signal the
  same way and then hands it to the caller's own handler (Python's ``KeyboardInterrupt``).
- :func:`resumable` marks a job that keeps its finished work (a sweep's journal, a campaign):
  its interruption reports ``"interrupted; N of M points kept, run again to resume"`` (``flights``
  for a campaign).

Child processes of a job (a process pool) should call :func:`ignore_interrupts` on start: a
terminal's Ctrl-C reaches the whole process group, and the parent alone decides what to do. A
child cannot do so before its first line runs, so children are started inside
:func:`interrupts_blocked`: the signal mask is the one thing a process inherits through ``fork``
and ``exec`` alike, and threads inherit it from the thread that starts them (a Dask cluster's
event-loop thread, which starts and restarts its worker processes).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, NoReturn

__all__ = [
    "INTERRUPT_SIGNALS",
    "Interrupted",
    "deferred",
    "exit_process",
    "finish_on_late_signal",
    "handle_interrupts",
    "ignore_interrupts",
    "interruption_behind",
    "interrupts_blocked",
    "note_published",
    "process_pool",
    "resumable",
    "stop_process_pool",
]

#: The signals that interrupt a job.
INTERRUPT_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)

#: Seconds between the re-deliveries of a signal swallowed in a callback, and how many are
#: tried before giving up (see _redeliver_unraisable).
_REDELIVERY_DELAY = 0.01
_REDELIVERY_ATTEMPTS = 1000
#: Signals swallowed by a callback and not raised yet; the hook's state.
_redelivery: list[int] = []
_redelivery_lock = threading.Lock()
_redelivery_running = False
_in_unraisable_hook = False


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived during a job (a ``BaseException``, like ``KeyboardInterrupt``,
    so that ``except Exception`` blocks do not swallow it).

    Attributes
    ----------
    signum : int
        The signal.
    kept : (int, int) or None
        ``(finished, total)`` items a resumable job keeps (:func:`resumable`), else None.
    unit : str
        What those items are (``"points"`` of a sweep, ``"flights"`` of a campaign).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)
        self.kept: tuple[int, int] | None = None
        self.unit: str = "points"

    @property
    def exit_status(self) -> int:
        """``128 + signum``: 130 for SIGINT, 143 for SIGTERM."""
        return 128 + self.signum

    def message(self) -> str:
        """The one line the command line prints: nothing written; or, for a resumable job, the
        points kept; or, after the job's outputs were published (:func:`note_published`), that
        they are complete."""
        if self.kept is not None:
            done, total = self.kept
            return f"interrupted; {done} of {total} {self.unit} kept, run again to resume"
        if _published:
            return f"interrupted; the outputs in {', '.join(_published)} were already complete"
        return "interrupted; nothing written"

    def __reduce__(self) -> tuple[type, tuple[int]]:
        return (type(self), (self.signum,))


def interruption_behind(exc: BaseException | None) -> Interrupted | None:
    """The :class:`Interrupted` that ``exc`` is, or that it was raised from or while handling.

    A signal can arrive while an extension module initialises (its Python-level imports run
    the handler), and the extension reports the failure as its own error *from* the
    interruption: pybind11 raises ``ImportError("initialization failed")`` whose ``__cause__``
    is the :class:`Interrupted`. Such an error is the interruption, and the command line
    reports it as one (its line and 128 + signum). The chain is followed the way a traceback
    shows it: ``__cause__``, else ``__context__`` unless it was suppressed (``raise ... from
    None``). None when no interruption is in it.

    Under :func:`handle_interrupts` two more errors are the interruption: any error while a
    signal Python swallowed (in a weakref callback or a finaliser) still waits for its
    re-delivery, and a broken process pool once a signal has arrived: a signal to the process
    group ends the pool's workers (SIGTERM is theirs to die of), and the parent may see the
    broken pool before its own handler has raised.
    """
    from concurrent.futures import BrokenExecutor

    seen: set[int] = set()
    broken = False
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Interrupted):
            return exc
        broken = broken or isinstance(exc, BrokenExecutor)
        seen.add(id(exc))
        if exc.__cause__ is not None:
            exc = exc.__cause__
        elif not exc.__suppress_context__:
            exc = exc.__context__
        else:
            exc = None
    if seen and _installed:
        with _redelivery_lock:
            waiting = list(_redelivery)
        if waiting:
            return Interrupted(waiting[-1])
        if broken and _received:
            return Interrupted(_received[0])
    return None


# Signal handlers run in the main thread only, so module state needs no lock.
_installed = False          # handle_interrupts() is active
_defer_depth = 0            # nesting of deferred()
_pending: list[int] = []    # signals held by deferred()
_saved: dict[int, Any] = {}  # handlers deferred() replaced outside handle_interrupts()
_published: list[str] = []  # folders whose outputs were published during handle_interrupts()
_received: list[int] = []   # signals that reached the handler during handle_interrupts()


def note_published(folders: Any) -> None:
    """Record that the outputs in ``folders`` are complete (called by
    :func:`refgov.io.results.staged_outputs` when it publishes), for :meth:`Interrupted.message`."""
    if _installed:
        _published.extend(str(f) for f in folders if str(f) not in _published)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_interrupted(signum: int, frame: Any) -> None:
    del frame
    _received.append(signum)
    if _defer_depth > 0:
        _pending.append(signum)
        return
    if _in_unraisable_hook:  # it would be swallowed again: the re-delivery sends it once more
        return
    _redelivery.clear()  # raised now: nothing left to re-deliver
    raise Interrupted(signum)


def _hold(signum: int, frame: Any) -> None:
    del frame
    _pending.append(signum)


def _redeliver_until_raised() -> None:
    """Send the swallowed signal to the main thread again until its handler has raised it."""
    global _redelivery_running
    for _ in range(_REDELIVERY_ATTEMPTS):
        time.sleep(_REDELIVERY_DELAY)
        with _redelivery_lock:
            if not _redelivery or not _installed:
                _redelivery_running = False
                return
            signum = _redelivery[-1]
        signal.pthread_kill(threading.main_thread().ident, signum)
    with _redelivery_lock:
        _redelivery_running = False


def _redeliver_unraisable(previous: Callable[[Any], None]) -> Callable[[Any], None]:
    """An unraisable hook that re-delivers an :class:`Interrupted` Python could not raise.

    A signal handler's exception raised inside a finaliser or a weakref callback (matplotlib's
    run at random moments) is "ignored" by Python: printed, and the interruption lost. The hook
    records the signal instead, and a thread sends it to the main thread again every
    ``_REDELIVERY_DELAY`` until the handler has raised it: a re-delivery that lands in this hook
    (the handler then returns without raising) or in another callback (which comes back here) is
    simply sent again, so no scheduling delay can lose it. A real signal (not
    ``_thread.interrupt_main``) also wakes a blocking call. Anything else goes to the previous
    hook.
    """

    def hook(unraisable: Any) -> None:
        global _in_unraisable_hook, _redelivery_running
        exc = unraisable.exc_value
        if not isinstance(exc, Interrupted):
            previous(unraisable)
            return
        _in_unraisable_hook = True
        try:
            with _redelivery_lock:
                _redelivery.append(exc.signum)
                if not _redelivery_running:
                    _redelivery_running = True
                    threading.Thread(target=_redeliver_until_raised, name="refgov-redeliver-signal",
                                     daemon=True).start()
        finally:
            _in_unraisable_hook = False

    return hook


@contextlib.contextmanager
def handle_interrupts() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` for the duration of the block.

    Does nothing outside the main thread (signal handlers can only be set there). The previous
    handlers are restored at the end.
    """
    global _installed
    if not _in_main_thread() or _installed:
        yield
        return
    previous = {s: signal.getsignal(s) for s in INTERRUPT_SIGNALS}
    _published.clear()
    _received.clear()
    for s in INTERRUPT_SIGNALS:
        signal.signal(s, _raise_interrupted)
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _redeliver_unraisable(previous_hook)
    _installed = True
    try:
        yield
    finally:
        _installed = False
        sys.unraisablehook = previous_hook
        with _redelivery_lock:
            _redelivery.clear()
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A critical section: a SIGINT or SIGTERM that arrives inside is raised when it ends.

    Under :func:`handle_interrupts` the held signal becomes :class:`Interrupted` at the end of
    the block; elsewhere it is re-raised to whatever handler the caller had (Python's default
    turns SIGINT into ``KeyboardInterrupt`` and lets SIGTERM end the process). Outside the main
    thread signals cannot arrive, and the block runs as it is.
    """
    global _defer_depth
    if not _in_main_thread():
        yield
        return
    if _defer_depth == 0 and not _installed:
        for s in INTERRUPT_SIGNALS:
            _saved[s] = signal.getsignal(s)
            signal.signal(s, _hold)
    _defer_depth += 1
    try:
        yield
    finally:
        _defer_depth -= 1
        if _defer_depth == 0:
            if _saved:
                for s, handler in _saved.items():
                    signal.signal(s, handler if handler is not None else signal.SIG_DFL)
                _saved.clear()
            if _pending:
                signum = _pending[0]
                _pending.clear()
                if _installed:
                    raise Interrupted(signum)
                signal.raise_signal(signum)  # to the caller's own handler, now restored


@contextlib.contextmanager
def resumable(total: int, kept: Callable[[], int], unit: str = "points") -> Iterator[None]:
    """Mark a job that keeps its finished points: an :class:`Interrupted` raised inside the block
    (or an error raised from one, :func:`interruption_behind`) leaves with
    ``kept = (kept(), total)``, so its message says how many remain for a rerun.

    Parameters
    ----------
    total
        Points of the whole job.
    kept
        Called on interruption: how many points are recorded durably.
    unit
        What the message calls them (``"flights"`` for a campaign).
    """
    try:
        yield
    except BaseException as exc:
        interrupted = interruption_behind(exc)
        if interrupted is not None:
            interrupted.kept = (int(kept()), int(total))
            interrupted.unit = unit
        raise


def finish_on_late_signal(status: int) -> None:
    """After a job has finished (its outputs complete), make a SIGINT or SIGTERM that arrives
    while the interpreter shuts down end the process at once with the job's own ``status``,
    instead of a ``KeyboardInterrupt`` traceback or a death by signal. For process entry points
    only (it flushes stdout and stderr and calls ``os._exit``)."""
    if not _in_main_thread():
        return

    def _finish(signum: int, frame: Any) -> None:
        del signum, frame
        import os
        import sys

        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)

    for s in INTERRUPT_SIGNALS:
        signal.signal(s, _finish)


def exit_process(status: int) -> NoReturn:
    """End a command-line process with ``status``, immune to a signal that arrives on the way out.

    Runs the ``atexit`` handlers (pools, clusters and logging are closed as usual) under
    :func:`finish_on_late_signal`, flushes stdout and stderr, and leaves with ``os._exit``: the
    interpreter's own finalization, after which a SIGTERM would kill the process (its handlers
    are reset to the defaults there) and which only frees memory, is skipped.
    """
    import atexit
    import os
    import sys

    finish_on_late_signal(status)
    with contextlib.suppress(BaseException):
        atexit._run_exitfuncs()  # (private, but what multiprocessing's children use too)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


@contextlib.contextmanager
def interrupts_blocked(signals: tuple[int, ...] = (signal.SIGINT,)) -> Iterator[None]:
    """Block ``signals`` in the calling thread for the block (``pthread_sigmask``).

    The processes forked or spawned in the block, and the threads started in it (and what those
    start later), begin with ``signals`` blocked: a Ctrl-C sent to the whole process group
    never reaches them, so none prints a traceback. A signal sent to this process meanwhile
    stays pending and is delivered (to the main thread's handler) when the block ends.
    Outside the main thread, or without ``pthread_sigmask``, the block runs as it is.
    """
    if not _in_main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def ignore_interrupts() -> None:
    """Make this (child) process ignore SIGINT and die on SIGTERM: the initializer of a job's
    worker processes.

    A terminal's Ctrl-C goes to the whole process group; the parent handles it and stops the
    workers (:func:`stop_process_pool`, by SIGTERM), which would otherwise each print a traceback
    or, having inherited the parent's handlers by ``fork``, outlive it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):  # started inside interrupts_blocked (process_pool)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGTERM,))


@contextlib.contextmanager
def process_pool(max_workers: int) -> Iterator[Any]:
    """A :class:`concurrent.futures.ProcessPoolExecutor` whose workers start with SIGINT and
    SIGTERM blocked and run :func:`ignore_interrupts`, stopped at once (:func:`stop_process_pool`) if the block raises
    or is interrupted, and shut down normally (waiting for its work) otherwise."""
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=max_workers, initializer=ignore_interrupts)
    try:
        # A forking pool starts all its processes at the first submission: here, with both
        # signals blocked, so that none arrives in a child before its initializer has run (the
        # child would raise the parent's Interrupted and print a traceback).
        with interrupts_blocked(INTERRUPT_SIGNALS):
            pool.submit(int)
        yield pool
    except BaseException:
        stop_process_pool(pool)
        raise
    pool.shutdown(wait=True)


def stop_process_pool(pool: Any) -> None:
    """Cancel a :class:`concurrent.futures.ProcessPoolExecutor`'s queued work and end its
    processes now, instead of waiting for the running tasks (what leaving its ``with`` block
    does)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # private, but stable
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=2)
    for process in processes:  # one still starting up (or stuck) on a loaded machine: SIGKILL
        with contextlib.suppress(Exception):
            if process.is_alive():
                process.kill()
                process.join(timeout=2)
