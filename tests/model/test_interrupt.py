"""A ctrl-C ends a run even where CasADi swallows it (``helisym.model.interrupt``).

The solver cases send a real SIGINT from a timer thread during a solve that takes seconds
uninterrupted (IPOPT about 8 s, Newton about 4 s here): without the module, IPOPT returns
``NonIpopt_Exception_Thrown`` and the Newton rootfinder raises, both reported as a failed solve
(``ConvergenceError``), which trims and sweeps catch and go on from.
"""
from __future__ import annotations

import signal
import threading
import time

import casadi as ca
import pytest

from helisym.model.interrupt import interrupt_noted, interruptible
from helisym.trim.harmonic import solve_ipopt, solve_newton


@pytest.fixture
def sigint_default():
    """Python's own SIGINT handler for the test (a background job of a non-interactive shell, as
    CI may be, starts with SIGINT ignored), restored afterwards."""
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, inherited)


def swallowed_sigint():
    """What CasADi does with a SIGINT inside its solvers: the KeyboardInterrupt is lost."""
    try:
        signal.raise_signal(signal.SIGINT)          # the handler runs before this returns
    except KeyboardInterrupt:
        pass


def test_a_swallowed_interrupt_is_raised_when_the_block_ends(sigint_default):
    with pytest.raises(KeyboardInterrupt):
        with interruptible():
            swallowed_sigint()
            assert interrupt_noted()
    assert not interrupt_noted()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler      # restored


def test_the_error_an_interrupt_became_is_replaced(sigint_default):
    with pytest.raises(KeyboardInterrupt) as info:
        with interruptible():
            swallowed_sigint()
            raise NotImplementedError("Wrong number or type of arguments for overloaded function")
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_without_an_interrupt_nothing_changes(sigint_default):
    with interruptible():
        pass
    with pytest.raises(ValueError, match="mine"):
        with interruptible():
            raise ValueError("mine")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_nested_blocks_and_decorated_functions(sigint_default):
    calls = []

    @interruptible()
    def inner(k):
        calls.append(k)
        if k == 2:
            swallowed_sigint()
        return k

    with pytest.raises(KeyboardInterrupt):
        with interruptible():
            assert inner(1) == 1 and not interrupt_noted()
            inner(2)                                 # its own block ends first and raises
            calls.append("not reached")
    assert calls == [1, 2]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert inner(3) == 3                             # a fresh outermost block: nothing noted


def test_an_ignored_sigint_stays_ignored():
    inherited = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interruptible():
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN       # nothing installed
            signal.raise_signal(signal.SIGINT)
        assert not interrupt_noted()
    finally:
        signal.signal(signal.SIGINT, inherited)


def test_other_threads_install_nothing(sigint_default):
    seen = []

    def work():
        with interruptible():
            seen.append(signal.getsignal(signal.SIGINT))

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen == [signal.default_int_handler]


def _slow_residual() -> ca.Function:
    """A 2-unknown residual whose evaluation takes ~0.1 s (a mapped SX chain the root does not depend on)."""
    x = ca.SX.sym("x")
    e = x
    for _ in range(100):
        e = ca.sin(e) + 0.5 * ca.cos(3.0 * e)
    n = 20000
    slow = ca.Function("slow", [x], [e]).map(n, "serial")
    z = ca.MX.sym("z", 2)
    return ca.Function("F", [z], [ca.vertcat(z[0] - 1.0 + 1e-30 * ca.sum2(slow(ca.repmat(z[1], 1, n))),
                                             z[1] ** 3 - 8.0)])


@pytest.mark.parametrize("solve", [solve_ipopt, solve_newton], ids=["ipopt", "newton"])
def test_a_sigint_during_a_solve_raises_keyboard_interrupt(sigint_default, solve):
    import os

    F = _slow_residual()
    fired = threading.Event()

    def send():
        fired.set()
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(0.3, send)
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            solve(F, [0.0, 50.0], max_iter=5000)
    finally:
        timer.cancel()
        timer.join()
    assert fired.is_set()
    assert time.monotonic() - t0 < 3.0, "the solve went on after the SIGINT"
