"""SIGINT and SIGTERM during a run: note the signal, let the run finish its step chunk.

Inside ``with Interrupts() as stop:`` the first SIGINT or SIGTERM only sets ``stop.signum``;
the run loop polls it after every step chunk, writes a checkpoint and closes the file. A
second signal raises ``KeyboardInterrupt`` at once (abort without a checkpoint). Handlers
can only be installed from the main thread; elsewhere the context manager does nothing and
signals keep their previous behaviour.
"""

from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    def __init__(self):
        self.signum = 0
        self._previous = {}

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum else ""

    def _handle(self, signum, frame):
        if self.signum:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc):
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous.clear()
        return False
