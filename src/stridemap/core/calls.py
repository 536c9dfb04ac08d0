"""Calling CasADi Functions on NumPy vectors through ``casadi.FunctionBuffer``: the call machinery.

The generic call path of a CasADi Function converts every argument and result to a ``DM``
(≈0.2 ms per stride); a :class:`BufferedCall` instead binds NumPy arrays to a
``FunctionBuffer`` once and evaluates in place. A buffer holds its own result arrays, work
vectors and CasADi memory, so it is for one thread: :class:`StrideBuffers` is one thread's set
for a :class:`~stridemap.core.returnmap.ReturnMap` (stride, Jacobian and start-apex check on
shared argument arrays), created on the thread's first call.

Example
-------
>>> import casadi as ca, numpy as np
>>> x = ca.MX.sym("x", 2)
>>> f = ca.Function("f", [x], [ca.sumsqr(x), 2 * x])
>>> call = BufferedCall(f, 2)
>>> call(np.array([3.0, 4.0]))
[array([25.]), array([6., 8.])]
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from . import integrator as dop853
from ..errors import IntegrationError

__all__ = ["BufferedCall", "StrideBuffers"]


class BufferedCall:
    """Evaluate a CasADi Function on NumPy vectors through a ``casadi.FunctionBuffer``.

    Avoids the DM conversions of the generic call path (≈0.2 ms per stride). Outputs are
    dense and returned as fresh arrays: the first ``n_vectors`` flat, the others as matrices
    (column-major). One buffer per instance, holding its own result arrays (slices of one
    array, ``flat``), work vectors and CasADi memory (``FunctionBuffer`` checks out its own),
    and its argument arrays (its own, or ``args`` shared with the other buffers of one thread,
    :class:`StrideBuffers`): not for concurrent use, so a
    :class:`~stridemap.core.returnmap.ReturnMap` keeps one set per thread.

    Parameters
    ----------
    f : casadi.Function
        The Function; its outputs must be dense.
    n_vectors : int
        The first ``n_vectors`` outputs are returned flat, the others as matrices.
    args : list of numpy.ndarray, optional
        Argument arrays to share (one per input of ``f``, of its sizes); default: its own.

    Attributes
    ----------
    args, res : list of numpy.ndarray
        The argument and result arrays bound to the buffer (``res`` are slices of ``flat``).
    flat : numpy.ndarray
        All results in one array.
    shapes : list
        The shape of each output.
    buf : casadi.FunctionBuffer
        The buffer; ``buf.ret()`` is the return code of the last evaluation (0: success).
    run : callable
        Evaluate in place, without arguments: reads ``args``, writes ``res`` (the fast path
        of ``ReturnMap.evaluate``; :meth:`__call__` copies values in and results out).
    """

    def __init__(self, f: ca.Function, n_vectors: int, args=None):
        self.f = f
        self.n_vectors = n_vectors  # the first n_vectors outputs are returned flat
        # ``args``: argument arrays shared with other buffers of the same thread (see StrideBuffers)
        self.args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())] if args is None else args
        # the results live in one array (one finiteness check covers them all), one slice each
        sizes = [f.nnz_out(i) for i in range(f.n_out())]
        self.flat = np.zeros(sum(sizes))
        ends = np.cumsum([0] + sizes)
        self.res = [self.flat[a:b] for a, b in zip(ends[:-1], ends[1:])]
        self.shapes = [f.size_out(i) for i in range(f.n_out())]
        for i in range(f.n_out()):
            if f.nnz_out(i) != f.numel_out(i):
                raise ValueError(f"output {i} of {f.name()} must be dense for a FunctionBuffer")
        if [a.size for a in self.args] != [f.nnz_in(i) for i in range(f.n_in())]:
            raise ValueError(f"shared arguments do not fit the inputs of {f.name()}")
        self.buf, self.run = f.buffer()
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r))

    def failure(self, rc: int) -> IntegrationError:
        """The error of a call that returned ``rc`` != 0."""
        why = dop853.RETURN_CODES.get(rc, "e.g. too many steps for a very stiff or heavily damped leg")
        return IntegrationError(f"CasADi could not evaluate {self.f.name()} (the integrator failed: {why})")

    def __call__(self, *values):
        """The outputs at the argument vectors ``values`` (fresh arrays; IntegrationError on failure)."""
        for a, v in zip(self.args, values):
            a[:] = v
        self.run()
        rc = self.buf.ret()
        if rc:
            raise self.failure(rc)
        return [r.copy() if i < self.n_vectors else r.reshape(shape, order="F").copy()
                for i, (r, shape) in enumerate(zip(self.res, self.shapes))]


class StrideBuffers(tuple):
    """One thread's ``(stride, stride_jac, start)`` :class:`BufferedCall` buffers of a :class:`ReturnMap`.

    The three share their argument arrays ``x``, ``u`` (touchdown angles, then the ground
    heights) and ``p``, so that :meth:`ReturnMap._evaluate_fast` writes a stride's arguments
    once for the start-apex check and the integration. A tuple, so ``stride, jac, start =
    P._calls()`` unpacks it as before.
    """

    def __new__(cls, stride: ca.Function, jac: ca.Function, start: ca.Function):
        first = BufferedCall(stride, 2)
        self = super().__new__(cls, (first, BufferedCall(jac, 2, first.args), BufferedCall(start, 1, first.args)))
        self.x, self.u, self.p = first.args
        return self
