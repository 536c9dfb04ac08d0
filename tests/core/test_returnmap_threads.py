"""One ReturnMap shared by several threads gives the single-threaded answers, bit for bit.

Sweep engines (thread pools, Dask workers) share one map between threads. Every stride
evaluated by four threads at once — at varied states, with and without the Jacobian,
including strides that raise a StrideError — must equal the single-threaded result
exactly: the same next apex, A, B, lift-off angles and event times, or the same error
class with the same message. CasADi releases the GIL while it evaluates, so the threads
really run concurrently.
"""
import os
import threading

import numpy as np
import pytest

from conftest import DEG, SCOUT2_DOUBLE_STANCE, SCOUT2_MID_FLIGHT, SLIP_STATES
from stridemap import ReturnMap, StrideError, ToeStubError

NTHREADS = 4
FIELDS = ("next", "liftoff", "x_advance", "stride_time", "event_times", "sequence", "label", "phases",
          "energy_start", "energy_end", "A", "B", "dliftoff_dx", "dliftoff_du", "dtimes_dx", "dtimes_du")


def _cases(base, n, seed, dx, du):
    """``n`` (x, u, jacobian) around the ``base`` strides: mostly valid strides, some stride errors."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        x, u = base[k % len(base)]
        x = np.asarray(x, float) + rng.uniform(-1, 1, len(x)) * dx
        u = np.asarray(u, float) + rng.uniform(-1, 1, len(u)) * du
        out.append((x, u, k % 3 != 0))
    return out


def _outcome(P, x, u, jacobian):
    try:
        s = P.evaluate(x, u, jacobian=jacobian)
    except Exception as exc:  # any exception: a CasADi assertion under threads must show as a mismatch
        return ("error", type(exc), str(exc))
    return ("ok", tuple(getattr(s, f) for f in FIELDS))


def _same(a, b):
    if a[0] != b[0]:
        return False
    if a[0] == "error":
        return a == b
    for va, vb in zip(a[1], b[1]):
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            if va is None or vb is None or va.shape != vb.shape or va.tobytes() != vb.tobytes():
                return False
        elif va != vb:
            return False
    return True


def _summary(r):
    return f"{r[1].__name__}: {r[2][:80]}" if r[0] == "error" else f"next apex {np.array2string(r[1][0], precision=6)}"


def _in_threads(P, cases, nthreads=NTHREADS):
    """Each thread evaluates every case, starting at a different offset (different states at once)."""
    n = len(cases)
    results = [[None] * n for _ in range(nthreads)]
    barrier = threading.Barrier(nthreads)

    def work(t):
        barrier.wait()
        for j in range(n):
            k = (j + t * n // nthreads) % n
            results[t][k] = _outcome(P, *cases[k])

    threads = [threading.Thread(target=work, args=(t,)) for t in range(nthreads)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    return results


def _check_shared(P, cases):
    ref = [_outcome(P, *c) for c in cases]
    kinds = {r[0] for r in ref}
    assert kinds == {"ok", "error"}, "the cases must include valid strides and stride errors"
    assert all(issubclass(r[1], (StrideError, ValueError)) for r in ref if r[0] == "error")
    n0 = P.n_evaluations
    results = _in_threads(P, cases)
    bad = [(t, k) for t in range(NTHREADS) for k in range(len(cases)) if not _same(results[t][k], ref[k])]
    assert not bad, f"{len(bad)} of {NTHREADS * len(cases)} threaded strides differ from the single-threaded " \
                    f"ones, e.g. case {bad[0][1]}: {_summary(results[bad[0][0]][bad[0][1]])} instead of " \
                    f"{_summary(ref[bad[0][1]])}"
    # the evaluation counter is exact: evaluate counts every stride that passed the input checks
    counted = sum(1 for r in ref if r[0] == "ok" or issubclass(r[1], StrideError) and r[1] is not ToeStubError)
    assert P.n_evaluations - n0 == NTHREADS * counted


def test_default_scout2_shared_by_four_threads(scout2):
    """The default map (compiled DOP853 driver when a compiler is present)."""
    cases = _cases(SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT, 300, 1, np.array([0.02, 0.03, 0.3, 0.6]),
                   3 * DEG)
    _check_shared(scout2, cases)


def test_default_slip_shared_by_four_threads(slip):
    _check_shared(slip, _cases(SLIP_STATES, 300, 2, np.array([0.1, 1.0]), 4 * DEG))


def test_interpreted_slip_shared_by_four_threads():
    P = ReturnMap("slip", compiled=False)
    _check_shared(P, _cases(SLIP_STATES, 60, 3, np.array([0.1, 1.0]), 4 * DEG))


def test_interpreted_scout2_shared_by_four_threads():
    P = ReturnMap("scout2", compiled=False)
    cases = _cases(SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT, 20, 4, np.array([0.02, 0.03, 0.3, 0.6]), 3 * DEG)
    _check_shared(P, cases)


@pytest.mark.parametrize("compiled", [False, "auto"])
def test_trajectory_and_integrator_stats_shared_by_threads(compiled):
    """Dense output, energy and the work counters (interpreted: a shared probe integrator) under
    threads; building an integrator silences CasADi's notice on fd 2, which must be restored."""
    P = ReturnMap("slip", compiled=compiled)
    x, u = SLIP_STATES[0]
    fd2 = os.fstat(2)
    ref_tr, ref_stats, ref_e = P.trajectory(x, u, n=50), P.integrator_stats(x, u), P.energy(x)
    bad = []
    barrier = threading.Barrier(NTHREADS)

    def work(t):
        barrier.wait()
        for k in range(4):
            tr = P.trajectory(x, u, n=50)
            if not (np.array_equal(tr.q, ref_tr.q) and np.array_equal(tr.leg_angle, ref_tr.leg_angle)):
                bad.append(("trajectory", t, k))
            if P.integrator_stats(x, u) != ref_stats:
                bad.append(("integrator_stats", t, k))
            if P.energy(x) != ref_e:
                bad.append(("energy", t, k))

    threads = [threading.Thread(target=work, args=(t,)) for t in range(NTHREADS)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not bad
    now = os.fstat(2)
    assert (now.st_dev, now.st_ino) == (fd2.st_dev, fd2.st_ino), "stderr was left redirected"
