"""An interrupt (Ctrl-C) is never lost.

Python raises ``KeyboardInterrupt`` wherever the main thread is running Python code when SIGINT arrives.
If that is a callback called from C, the exception cannot propagate: CPython reports it as *unraisable*
("Exception ignored on calling ctypes callback function") and the C code goes on. numba's compiler calls
such a callback (llvmlite's object cache) while it compiles the simulation kernels, so a Ctrl-C in the
first minutes of a command was dropped and the command ran to the end and exited 0.

:func:`interrupts_never_lost` installs a :data:`sys.unraisablehook` that, for a swallowed
``KeyboardInterrupt``, simulates the SIGINT again (:func:`_thread.interrupt_main`) from a thread started
with the block, :data:`REDELIVERY_DELAY_S` after the hook has returned (called from the hook itself, the
handler would raise inside the hook, where the exception is swallowed too). Python's handler then runs at
the main thread's next Python instruction, and the command stops as for any Ctrl-C; an interrupt that
lands in a callback again is delivered again. Other unraisable exceptions go to the previous hook.
"""

from __future__ import annotations

import _thread
import queue
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: Seconds between a swallowed ``KeyboardInterrupt`` and its re-delivery.
REDELIVERY_DELAY_S = 0.05


@contextmanager
def interrupts_never_lost() -> Iterator[None]:
    """Within the block, a ``KeyboardInterrupt`` swallowed by a C callback is delivered again."""
    previous = sys.unraisablehook
    swallowed: queue.SimpleQueue = queue.SimpleQueue()  # put() is one C call: nothing in the hook to interrupt

    def hook(unraisable) -> None:
        if issubclass(unraisable.exc_type, KeyboardInterrupt):
            swallowed.put(True)
        else:
            previous(unraisable)

    def redeliver() -> None:
        while swallowed.get():
            time.sleep(REDELIVERY_DELAY_S)  # the hook has returned
            while not swallowed.empty():  # one interrupt for a burst
                if not swallowed.get():
                    return
            _thread.interrupt_main(signal.SIGINT)

    worker = threading.Thread(target=redeliver, name="aero-bench-interrupts", daemon=True)
    worker.start()
    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous
        swallowed.put(False)
        worker.join()
