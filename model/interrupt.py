"""A ctrl-C stops helisym's long runs, even where CasADi would turn it into a failure.

Python handles a SIGINT by raising ``KeyboardInterrupt`` at the next Python code run. Inside
CasADi that code is often CasADi's own, and there the interrupt is lost or changes its kind
(measured with CasADi 3.8.2, one SIGINT each):

- IPOPT (``nlpsol``) checks for it, stops and *returns* with status ``NonIpopt_Exception_Thrown``;
- the Newton ``rootfinder`` and CVODES raise ``RuntimeError`` (CVODES: ``CV_RHSFUNC_FAIL``);
- a ``casadi.Callback`` that raises it makes the calling solver raise ``RuntimeError``;
- the SWIG wrappers call Python while they convert arguments (``shape``, ``__array__``): an
  interrupt raised there is dropped, or comes out as ``NotImplementedError`` ("Wrong number or
  type of arguments") or ``SystemError``.

A trim that catches solver failures to try another start, or a sweep that records a failed point
and goes on, then takes the ctrl-C for one more failure and continues -- a margin sweep once
finished its 39 points after a SIGINT (``tests/reliability/test_faults.py``). :func:`interruptible`
makes the interrupt stick: while one is active, a handler notes every SIGINT before doing what the
process did before (Python's handler raises ``KeyboardInterrupt``), and every active block that
ends after a SIGINT raises ``KeyboardInterrupt``, whatever the block raised or returned. The
solver entry points (trims, the Newton and IPOPT solves, simulations, the sweep's points, the CLI)
run inside one, so a ctrl-C ends them at the latest when the solve in progress returns.

Only the main thread receives signals: elsewhere :func:`interruptible` does nothing. Where SIGINT
is ignored (a background job of a non-interactive shell inherits it so), or handled by a handler
not installed from Python, nothing is installed either: a SIGINT the process ignores stays ignored.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading

__all__ = ["interruptible", "interrupt_noted"]

_depth = 0                      # active blocks (main thread only)
_noted = False                  # a SIGINT arrived since the outermost block began
_previous = None                # the handler the outermost block replaced


def _handler(signum, frame):
    global _noted
    _noted = True
    if callable(_previous):
        _previous(signum, frame)              # Python's default: raise KeyboardInterrupt here
    elif _previous == signal.SIG_DFL:         # the process asked to die of SIGINT
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    else:
        raise KeyboardInterrupt


def interrupt_noted() -> bool:
    """True if a SIGINT has arrived since the outermost :func:`interruptible` block began."""
    return _noted


class interruptible(contextlib.ContextDecorator):
    """Context (or decorator) in which a SIGINT is noted, and raised as ``KeyboardInterrupt`` when
    the block ends, even if CasADi swallowed it or turned it into another error (see the module).

    Blocks nest: the outermost one installs the handler and restores the previous one when it
    ends; every block ending after a SIGINT raises ``KeyboardInterrupt`` (from ``None``: the
    solver error it replaces is an artefact of the interrupt).
    """

    def _recreate_cm(self):
        return type(self)()                    # a fresh context for each call of a decorated function

    def __enter__(self):
        global _depth, _noted, _previous
        self._active = threading.current_thread() is threading.main_thread()
        if not self._active:
            return self
        if _depth == 0:
            previous = signal.getsignal(signal.SIGINT)
            if previous is None or previous == signal.SIG_IGN:
                self._active = False
                return self
            try:
                signal.signal(signal.SIGINT, _handler)
            except ValueError:  # pragma: no cover - not the main interpreter
                self._active = False
                return self
            _previous, _noted = previous, False
        _depth += 1
        return self

    def __exit__(self, exc_type, exc, tb):
        global _depth, _noted, _previous
        if not self._active:
            return False
        _depth -= 1
        noted = _noted
        if _depth == 0:
            signal.signal(signal.SIGINT, _previous)
            _previous, _noted = None, False
        if noted and not (exc_type is not None and issubclass(exc_type, KeyboardInterrupt)):
            raise KeyboardInterrupt from None
        return False
