"""SIGINT and SIGTERM during a run: caught, recorded, and turned into a stop only where that is safe.

A run stops at once when a signal comes during its preparation (or a second one during the loading):
:meth:`Interrupts.interruptible` runs such a part, and the handler raises ``KeyboardInterrupt`` into it.
The first signal of the loading only asks it to stop at its next check, after a checkpoint
(:attr:`Interrupts.later`, :attr:`Interrupts.caught`).

Why the handler does not simply raise: Python runs a signal handler in the main thread at the next
bytecode boundary of whatever Python code runs then, and early in a process that is mostly not
grainlab's: numba loading its cached kernels (imports, code generated and run with ``exec``, llvmlite's
ctypes callbacks). An exception raised from the handler there goes wrong in two ways, both seen under
load in ``tests/test_resume.py``:

- in a ctypes callback (``ExecutionEngine._raw_object_cache_notify``) or a ``__del__`` it is printed as
  "Exception ignored" and dropped: the signal is lost and the preparation goes on for minutes;
- passing through code run by ``exec`` of a string, it sets CPython's flag of an unhandled
  ``KeyboardInterrupt``, which stays set although grainlab catches the exception: a process started with
  ``python -m grainlab`` then kills itself with SIGINT when it exits (status −2 instead of 128 + 15).

So the handler raises only when grainlab's own code runs between the interrupted frame and the
interruptible part, which then unwinds through grainlab code alone (its ``finally`` clauses) to the
part's caller. While other code runs, the handler has itself called again a moment later
(:data:`RETRY`; a short-lived thread sets the signal again with ``_thread.interrupt_main``: set from the
handler itself, it would run the handler again at once, inside itself), until that code has returned to
grainlab's. Inside compiled code no bytecode runs: the handler runs when the kernel returns.
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import threading
import time

# grainlab's own code: the frames a stop may unwind (named as the code objects name their files)
PACKAGE = os.path.dirname(os.path.dirname(__file__)) + os.sep
SIGNALS = (signal.SIGINT, signal.SIGTERM)
RETRY = 0.002  # s: how soon the handler looks again while other code than grainlab's runs


class Interrupts:
    """The signals of one run: ``caught``, the first (a number, or None); ``later``: True while the first
    signal only asks the run to stop at its next check (the loading)."""

    def __init__(self):
        self.caught = None
        self.later = False
        self._parts = 0  # interruptible parts running
        self._lock = _thread.allocate_lock()  # held while a retry sets the signal again
        self._open = False  # retries may set the signal (the handlers are installed)
        self._retrying = False  # a retry is on its way

    @property
    def name(self) -> str | None:
        return None if self.caught is None else signal.Signals(self.caught).name

    @contextlib.contextmanager
    def catching(self):
        """SIGINT and SIGTERM handled by this object within the block (in the main thread only: elsewhere,
        as in a Dask worker, signals are not this run's)."""
        old = {}
        if threading.current_thread() is threading.main_thread():
            old = {s: signal.signal(s, self._handle) for s in SIGNALS}
            self._open = True
        try:
            yield self
        finally:
            with self._lock:  # no retry sets a signal from here on
                self._open = False
            _flush()  # one set before is handled now, by this object's handler (outside a part: it returns)
            for s, h in old.items():
                signal.signal(s, signal.SIG_DFL if h is None else h)

    def interruptible(self, part, *args):
        """``part(*args)``, which a signal stops at once with ``KeyboardInterrupt`` (unless :attr:`later`);
        also at its start, if a signal came before it."""
        if self.caught is not None and not self.later:
            raise KeyboardInterrupt
        self._parts += 1
        try:
            return part(*args)
        finally:
            self._parts -= 1

    def _handle(self, signum, frame):
        first = self.caught is None
        self.caught = self.caught or signum
        if (self.later and first) or not self._parts:
            return  # the loading stops at its next check; outside a part, the run looks at `caught` itself
        if _safe(frame):
            raise KeyboardInterrupt
        if not self._retrying:  # other code runs: look again in a moment
            self._retrying = True
            _thread.start_new_thread(self._retry, (signum,))  # (no threading locks taken in a handler)

    def _retry(self, signum):
        time.sleep(RETRY)
        with self._lock:
            self._retrying = False
            if self._open:
                _thread.interrupt_main(signum)


def _flush():
    """Nothing: calling it lets the main thread handle a signal set before (at the call's first bytecode)."""


_PART = Interrupts.interruptible.__code__


def _safe(frame) -> bool:
    """Whether only grainlab's code runs from ``frame`` up to the innermost interruptible part."""
    while frame is not None:
        if frame.f_code is _PART:
            return True
        if not frame.f_code.co_filename.startswith(PACKAGE):
            return False
        frame = frame.f_back
    return False
