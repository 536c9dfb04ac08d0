"""Computations behind ``make figures`` and ``docs/reproduction.md``.

Everything here uses the project's public API with one parameter set — the
defaults of :class:`~stridemap.core.params.SlipParams` (Table 3.1) and
:class:`~stridemap.core.params.Scout2Params` (Table 2.3 with k_b = k_f = 7040 N/m per
virtual leg, passive: no damping, no torque). Nothing is tuned per figure.

Pieces
------
SLIP (Section 3.3)
    :func:`slip_convergence` (Figs. 3.4/3.5), :func:`slip_energy_curve` (Fig. 3.7:
    the fixed points on one energy level, parametrised by the apex speed, which
    passes the fold where the touchdown angle turns back) and
    :func:`slip_simulated_curve` (the thesis's own procedure: iterate the map
    from the initial apex and record the speed it converges to).
Scout II (Sections 3.4, 4.2, 4.3)
    :func:`fig310_fixed_point`; :class:`FamilyData` (a symmetric family as
    arrays, with branch folds and interpolated sequence switches);
    :func:`scan_symmetric` (a residual scan over (γ_b, γ_f) at fixed pitch rate,
    Newton from every local minimum — the search for branches off the main
    one); :func:`min_radius` / :func:`stability_onset` (the smallest non-unit
    eigenvalue modulus along a family, and the speed where it reaches 1).
Parallel tasks
    :func:`run_tasks` runs module-level task functions in worker processes
    (one :class:`~stridemap.core.returnmap.ReturnMap` per process) with a tqdm bar.

Example
-------
>>> from stridemap import ReturnMap
>>> from stridemap.thesis.reproduction import FamilyData
>>> from stridemap.solvers.continuation import symmetric_family
>>> fam = symmetric_family(ReturnMap("scout2", compiled=False), 0.35, 3.0, thetadot_max=0.5, max_points=3)
>>> FamilyData.from_family(fam).thetadot.size >= 2
True
"""
from __future__ import annotations

import csv
import math
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from ..solvers.continuation import symmetric_family
from ..errors import NoConvergenceError, StrideError
from ..solvers.fixedpoint import fixed_touchdown, neutral_angle, symmetric
from ..core.returnmap import ReturnMap
from ..core.mapcache import shared_map

__all__ = [
    "DEG", "SCAN_GB_DEG", "SCAN_GF_DEG", "FIG310_TOUCHDOWN_DEG", "FIG310_GUESS", "SlipConvergence",
    "EnergyCurve", "FamilyData", "slip_convergence", "slip_energy_curve", "slip_simulated_curve",
    "fig310_fixed_point", "family", "member_at", "sequence_switch_refined", "scan_symmetric",
    "classify_solutions", "branch_through", "on_family", "min_radius", "stability_onset",
    "task", "TASKS", "task_family", "task_scan", "task_min_radius", "task_onset", "task_branch",
    "task_slip_curve", "task_slip_sim", "run_tasks", "run_calls", "write_csv",
]

DEG = math.pi / 180.0
#: Fig. 3.10: touchdown angles and initial guess (y, θ, ẋ, θ̇) of the thesis.
FIG310_TOUCHDOWN_DEG = (16.0, 12.0)
FIG310_GUESS = (0.38, 0.0, 1.4, 120.0 * DEG)

_SOLVE_ERRORS = (NoConvergenceError, StrideError, ValueError)
#: Grid of touchdown angles [deg] searched by :func:`scan_symmetric` (back, front).
SCAN_GB_DEG = (-60.0, 85.0)
SCAN_GF_DEG = (-85.0, 60.0)


def write_csv(path, header, rows):
    """Write ``rows`` (iterables) under ``header`` to ``path``."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([_fmt(v) for v in r])


def _fmt(v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else f"{float(v):.12g}"
    return v


# ---------------------------------------------------------------------------------------------
# SLIP (Section 3.3)
# ---------------------------------------------------------------------------------------------
@dataclass
class SlipConvergence:
    """Open-loop strides from one apex at a fixed touchdown angle (Figs. 3.4/3.5).

    states: apex (y, ẋ) per stride (row 0 is the start); t, y, x, leg_length,
    leg_angle, contact: dense samples of the first ``dense`` strides, stitched in time;
    stride_start: start time of each dense stride; gamma: touchdown angle [rad].
    """

    gamma: float
    states: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    leg_length: np.ndarray
    leg_angle: np.ndarray
    contact: np.ndarray
    stride_start: np.ndarray


def slip_convergence(S: ReturnMap, y0=1.0, xdot0=7.0, gamma_deg=26.0, strides=60, dense=6,
                     samples=200) -> SlipConvergence:
    g = gamma_deg * DEG
    states = S.iterate([y0, xdot0], [g], strides)
    ts, xs, ys, ls, gs, cs, starts = [], [], [], [], [], [], []
    t0 = x0 = 0.0
    for n in range(min(dense, strides)):
        tr = S.trajectory(states[n], [g], n=samples)
        keep = slice(0, None) if n == 0 else slice(1, None)
        ts.append(tr.t[keep] + t0)
        xs.append(tr.q[keep, 0] + x0)
        ys.append(tr.q[keep, 1])
        ls.append(tr.leg_length[keep, 0])
        gs.append(tr.leg_angle[keep, 0])
        cs.append(tr.contact[keep, 0])
        starts.append(t0)
        t0 += tr.stride.stride_time
        x0 += tr.stride.x_advance
    return SlipConvergence(gamma=g, states=states, t=np.concatenate(ts), x=np.concatenate(xs),
                           y=np.concatenate(ys), leg_length=np.concatenate(ls),
                           leg_angle=np.concatenate(gs), contact=np.concatenate(cs),
                           stride_start=np.array(starts))


@dataclass
class EnergyCurve:
    """SLIP fixed points on the energy level of the apex (y0, v0) (Fig. 3.7), in arc order.

    The level ½mẋ² + mgy = E is followed first by apex speed (each point is the
    neutral touchdown angle of an apex (y(ẋ), ẋ), i.e. a fixed point P(x, γ) = x),
    which passes the ``fold`` where γ is largest; the speed itself is largest at the
    ``turn``, after which the curve is followed by touchdown angle with
    ``fixed_touchdown(..., pin=("energy", E))`` down to the ``end`` (the apex reaches
    the touchdown height, toe stub; ``end_margin`` = y − l0 cos γ there).
    ``lam`` is the eigenvalue of the map restricted to the energy level (the
    non-unit eigenvalue of A); ``stable`` is |lam| < 1. ``unit_crossing`` /
    ``flip_crossing``: ẋ where lam = +1 / −1. ``check_pin``: largest state difference
    between the neutral-angle points and the energy-pinned ``fixed_touchdown``
    re-solved from a perturbed guess at five of their angles.
    """

    v0: float
    y0: float
    energy: float
    xdot: np.ndarray
    y: np.ndarray
    gamma: np.ndarray
    lam: np.ndarray
    stable: np.ndarray
    fold: tuple
    turn: tuple
    end: tuple
    end_margin: float
    unit_crossing: float
    flip_crossing: float
    check_pin: float

    @property
    def stable_range(self):
        """(γ_min, γ_max) [rad] of the stable fixed points."""
        g = self.gamma[self.stable]
        return (float(g.min()), float(g.max())) if g.size else (math.nan, math.nan)


def _neutral_or_none(S, y, xd, guess):
    try:
        return neutral_angle(S, y, xd, guess=guess, tol=1e-10)
    except _SOLVE_ERRORS:
        if guess is None:
            return None
        try:
            return neutral_angle(S, y, xd, tol=1e-10)
        except _SOLVE_ERRORS:
            return None


def slip_energy_curve(S: ReturnMap, v0, y0=1.0, dv=0.01, below=0.6, dgamma_deg=0.1,
                      flip_span_deg=8.0) -> EnergyCurve:
    """Fixed points on the energy level of apex (y0, v0): from v0 − ``below`` to the toe stub."""
    from scipy.optimize import brentq, minimize_scalar

    p = S.params
    E = S.energy([y0, v0])

    def y_of(xd):
        return (E - 0.5 * p.m * xd ** 2) / (p.m * p.g)

    pts = {}
    first = _neutral_or_none(S, y0, v0, None)
    if first is None:
        raise NoConvergenceError(f"no neutral angle at the apex (y={y0}, xdot={v0})")
    pts[v0] = first
    last_ok, first_bad = v0, None
    for sgn in (+1, -1):
        guess = first.touchdown
        k = 1
        while True:
            xd = v0 + sgn * k * dv
            if sgn < 0 and xd < v0 - below - 1e-12:
                break
            fp = _neutral_or_none(S, y_of(xd), xd, guess)
            if fp is None:
                if sgn > 0:
                    first_bad = xd
                break
            pts[xd] = fp
            guess = fp.touchdown
            if sgn > 0:
                last_ok = xd
            k += 1
    # the speed maximum (turn): bisect between the last neutral angle and the first failure
    if first_bad is not None:
        a, b, ga = last_ok, first_bad, pts[last_ok].touchdown
        for _ in range(40):
            m = 0.5 * (a + b)
            fp = _neutral_or_none(S, y_of(m), m, ga)
            if fp is None:
                b = m
            else:
                a, ga = m, fp.touchdown
                pts[m] = fp
            if b - a < 1e-10:
                break
    xd_sorted = sorted(pts)
    fps = [pts[v] for v in xd_sorted]
    # beyond the turn: continue in the touchdown angle on the energy level (pin)
    flip = []
    g_turn, x = fps[-1].touchdown[0], fps[-1].state
    k = 1
    while k * dgamma_deg <= flip_span_deg:
        g = g_turn - k * dgamma_deg * DEG
        try:
            fp = fixed_touchdown(S, [g], x, pin=("energy", E), tol=1e-10)
        except _SOLVE_ERRORS:
            break
        if np.max(np.abs(fp.state - x)) > 0.05:
            break
        flip.append(fp)
        x = fp.state
        k += 1
    allf = fps + flip
    xd = np.array([f.state[1] for f in allf])
    ys = np.array([f.state[0] for f in allf])
    gam = np.array([f.touchdown[0] for f in allf])
    lam = np.array([f.stability.eigenvalues_energy_level[0].real for f in allf])
    stable = np.abs(lam) < 1.0
    nfirst = len(fps)
    # fold: largest touchdown angle (refined in the speed parametrisation)
    k = int(np.argmax(gam[:nfirst]))
    fold = (float(gam[k]), float(xd[k]))
    if 0 < k < nfirst - 1:
        def neg_gamma(v):
            f = _neutral_or_none(S, y_of(v), v, fps[k].touchdown)
            return -f.touchdown[0] if f is not None else 0.0
        r = minimize_scalar(neg_gamma, bounds=(xd[k - 1], xd[k + 1]), method="bounded",
                            options={"xatol": 1e-8})
        fold = (float(-r.fun), float(r.x))

    def crossing(level):
        s = lam[:nfirst] - level
        idx = np.where(np.sign(s[:-1]) != np.sign(s[1:]))[0]
        if not idx.size:
            return math.nan
        i = int(idx[0])

        def f(v):
            ff = _neutral_or_none(S, y_of(v), v, fps[i].touchdown)
            return ff.stability.eigenvalues_energy_level[0].real - level
        try:
            return float(brentq(f, xd[i], xd[i + 1], xtol=1e-9))
        except (ValueError, AttributeError):
            return float(0.5 * (xd[i] + xd[i + 1]))

    unit = crossing(1.0)
    flip_x = crossing(-1.0)
    if not np.isfinite(flip_x) and flip and lam[nfirst - 1] > -1 > lam[nfirst]:
        flip_x = float(xd[nfirst - 1])
    turn = (float(gam[nfirst - 1]), float(xd[nfirst - 1]))
    end = (float(gam[-1]), float(xd[-1]))
    margin = float(ys[-1] - p.l0 * math.cos(gam[-1]))
    # the same fixed points through the energy pin of fixed_touchdown
    check = 0.0
    for j in np.linspace(0, nfirst - 1, 5).astype(int):
        guess = fps[j].state + np.array([0.003, -0.01])
        try:
            f2 = fixed_touchdown(S, fps[j].touchdown, guess, pin=("energy", E), tol=1e-10)
            check = max(check, float(np.max(np.abs(f2.state - fps[j].state))))
        except _SOLVE_ERRORS:
            check = math.inf
    return EnergyCurve(v0=float(v0), y0=float(y0), energy=float(E), xdot=xd, y=ys, gamma=gam, lam=lam,
                       stable=stable, fold=fold, turn=turn, end=end, end_margin=margin, unit_crossing=unit,
                       flip_crossing=flip_x, check_pin=check)


def slip_simulated_curve(S: ReturnMap, v0, gammas_deg, y0=1.0, max_strides=400, tol=1e-9):
    """The thesis's Fig. 3.7 procedure: from apex (y0, v0) at fixed γ, iterate until convergence.

    Returns arrays (γ [rad], converged speed [m/s] or NaN, strides used, outcome text).
    """
    out_g, out_v, out_n, out_why = [], [], [], []
    for gd in gammas_deg:
        g = gd * DEG
        x = np.array([y0, v0], float)
        v, why, n = math.nan, f"no convergence in {max_strides} strides", max_strides
        for n in range(1, max_strides + 1):
            try:
                x1 = S(x, [g])
            except StrideError as exc:
                why = type(exc).__name__
                break
            if np.max(np.abs(x1 - x)) < tol:
                v, why = float(x1[1]), "converged"
                break
            x = x1
        out_g.append(g)
        out_v.append(v)
        out_n.append(n)
        out_why.append(why)
    return np.array(out_g), np.array(out_v), np.array(out_n), out_why


# ---------------------------------------------------------------------------------------------
# Scout II: Fig. 3.10
# ---------------------------------------------------------------------------------------------
def fig310_fixed_point(P: ReturnMap, **kw):
    """The Fig. 3.10 solve: fixed touchdown angles (16°, 12°) from the thesis's guess."""
    return fixed_touchdown(P, np.array(FIG310_TOUCHDOWN_DEG) * DEG, FIG310_GUESS, **kw)


# ---------------------------------------------------------------------------------------------
# Scout II: symmetric families as arrays
# ---------------------------------------------------------------------------------------------
def _swapped_pair(seq_a, seq_b):
    """Two events whose order differs between sequences a and b (or None)."""
    pos_a = {e: i for i, e in enumerate(seq_a)}
    pos_b = {e: i for i, e in enumerate(seq_b)}
    common = [e for e in seq_a if e in pos_b and e != "apex"]
    best = None
    for i, e1 in enumerate(common):
        for e2 in common[i + 1:]:
            if (pos_a[e1] - pos_a[e2]) * (pos_b[e1] - pos_b[e2]) < 0:
                gap = abs(pos_a[e1] - pos_a[e2])
                if best is None or gap < best[0]:
                    best = (gap, e1, e2)
    return None if best is None else best[1:]


@dataclass
class FamilyData:
    """A symmetric family (Section 4.2) as arrays, SI units and radians.

    Per point: thetadot, theta, gamma_b, gamma_f (touchdown), gamma_b_lo, gamma_f_lo,
    energy, rho (largest non-unit |λ|), stable, label (event sequence), eig (all four
    eigenvalues of A), unit (the energy eigenvalue), full_residual (‖P(x,u) − x‖∞),
    times (event name → time). ``events``: (index, kind, detail) from the continuation;
    ``folds``: indices where θ̇ turns back; ``switches``: where the sequence changes,
    located by linear interpolation of the time gap of the two events that swap order
    (dicts with index, thetadot, gamma_b, gamma_f, from, to, events).
    """

    y: float
    xdot: float
    stop_reason: str
    thetadot: np.ndarray
    theta: np.ndarray
    gamma_b: np.ndarray
    gamma_f: np.ndarray
    gamma_b_lo: np.ndarray
    gamma_f_lo: np.ndarray
    energy: np.ndarray
    rho: np.ndarray
    stable: np.ndarray
    label: list
    eig: np.ndarray
    unit: np.ndarray
    full_residual: np.ndarray
    stride_time: np.ndarray
    times: list
    events: list = field(default_factory=list)
    folds: list = field(default_factory=list)
    switches: list = field(default_factory=list)
    evaluations: int = 0

    @classmethod
    def from_family(cls, fam) -> "FamilyData":
        pts = fam.points
        arr = lambda f: np.array([f(p) for p in pts], dtype=float)
        eig = np.array([p.stability.eigenvalues for p in pts], dtype=complex).reshape(len(pts), -1)
        unit = np.array([p.stability.unit_eigenvalue if p.stability.unit_eigenvalue is not None else np.nan
                         for p in pts], dtype=complex)
        d = cls(y=fam.y, xdot=fam.xdot, stop_reason=fam.stop_reason,
                thetadot=arr(lambda p: p.state[3]), theta=arr(lambda p: p.state[1]),
                gamma_b=arr(lambda p: p.touchdown[0]), gamma_f=arr(lambda p: p.touchdown[1]),
                gamma_b_lo=arr(lambda p: p.liftoff[0]), gamma_f_lo=arr(lambda p: p.liftoff[1]),
                energy=arr(lambda p: p.energy), rho=arr(lambda p: p.stability.spectral_radius),
                stable=np.array([p.stability.stable for p in pts], bool),
                label=[p.stride.label or "+".join(p.stride.sequence) for p in pts], eig=eig, unit=unit,
                full_residual=arr(lambda p: p.full_residual), stride_time=arr(lambda p: p.stride.stride_time),
                times=[dict(p.stride.event_times) for p in pts],
                events=[(e.index, e.kind, e.detail) for e in fam.events],
                folds=[e.index for e in fam.events if e.kind == "fold"], evaluations=fam.evaluations)
        seqs = [tuple(p.stride.sequence) for p in pts]
        for k in range(1, len(pts)):
            if d.label[k] == d.label[k - 1]:
                continue
            pair = _swapped_pair(seqs[k - 1], seqs[k])
            s = 0.5
            if pair is not None:
                e1, e2 = pair
                g0 = d.times[k - 1].get(e1, np.nan) - d.times[k - 1].get(e2, np.nan)
                g1 = d.times[k].get(e1, np.nan) - d.times[k].get(e2, np.nan)
                if np.isfinite(g0) and np.isfinite(g1) and g0 != g1:
                    s = float(np.clip(g0 / (g0 - g1), 0.0, 1.0))
            lerp = lambda a: float(a[k - 1] + s * (a[k] - a[k - 1]))
            d.switches.append(dict(index=k, thetadot=lerp(d.thetadot), gamma_b=lerp(d.gamma_b),
                                   gamma_f=lerp(d.gamma_f), rho=lerp(d.rho), energy=lerp(d.energy),
                                   frm=d.label[k - 1], to=d.label[k], events=pair))
        return d

    @property
    def n(self) -> int:
        return int(self.thetadot.size)

    def segments(self):
        """Index ranges [start, stop) of the pieces between folds (neighbours share the fold point)."""
        cuts = [0] + [k for k in self.folds if 0 < k < self.n - 1] + [self.n - 1]
        return [(a, b + 1) for a, b in zip(cuts[:-1], cuts[1:])]

    def branch(self):
        """Per point: 0 before the first fold (the branch from the pronk), 1 after it, ..."""
        out = np.zeros(self.n, int)
        for k in self.folds:
            out[k:] += 1
        return out

    def window(self, thetadot_max, branch=None):
        """Boolean mask of the points with θ̇ ≤ ``thetadot_max`` (on one branch if given)."""
        m = self.thetadot <= thetadot_max + 1e-12
        if branch is not None:
            m &= self.branch() == branch
        return m

    def csv_rows(self):
        br = self.branch()
        for k in range(self.n):
            ev = self.eig[k]
            yield [self.y, self.xdot, br[k], self.thetadot[k] / DEG, self.theta[k], self.gamma_b[k] / DEG,
                   self.gamma_f[k] / DEG, self.gamma_b_lo[k] / DEG, self.gamma_f_lo[k] / DEG, self.energy[k],
                   self.stride_time[k], self.label[k], self.rho[k], bool(self.stable[k]),
                   abs(self.unit[k] - 1.0) if np.isfinite(self.unit[k]) else np.nan,
                   *[v for z in ev for v in (z.real, z.imag)], self.full_residual[k]]

    CSV_HEADER = ["y_m", "xdot_mps", "branch", "thetadot_degps", "theta_rad", "gamma_b_td_deg", "gamma_f_td_deg",
                  "gamma_b_lo_deg", "gamma_f_lo_deg", "energy_J", "stride_time_s", "sequence", "rho", "stable",
                  "abs_unit_eig_minus_1", "eig1_re", "eig1_im", "eig2_re", "eig2_im", "eig3_re", "eig3_im",
                  "eig4_re", "eig4_im", "full_residual"]


def family(P: ReturnMap, y, xdot, thetadot_max_deg=600.0, step_max=0.05, max_points=400) -> FamilyData:
    """:func:`~stridemap.solvers.continuation.symmetric_family` from the pronk, as :class:`FamilyData`."""
    fam = symmetric_family(P, y, xdot, thetadot_max=thetadot_max_deg * DEG, step_max=step_max,
                           max_points=max_points)
    return FamilyData.from_family(fam)


def member_at(P: ReturnMap, fd: FamilyData, seg, thetadot):
    """The member of segment ``seg`` = (start, stop) of a family at pitch rate ``thetadot`` (or None)."""
    a, b = seg
    th = fd.thetadot[a:b]
    if not (min(th) - 1e-12 <= thetadot <= max(th) + 1e-12):
        return None
    order = np.argsort(th)
    th_s = th[order]
    guess = [np.interp(thetadot, th_s, v[a:b][order]) for v in (fd.theta, fd.gamma_b, fd.gamma_f)]
    try:
        return symmetric(P, fd.y, fd.xdot, thetadot, guess=guess, tol=1e-11)
    except _SOLVE_ERRORS:
        return None


def sequence_switch_refined(P: ReturnMap, fd: FamilyData, sw, tol=1e-7):
    """Bisect in θ̇ (symmetric solves) the sequence switch ``sw`` of :attr:`FamilyData.switches`.

    Returns (θ̇, γ_b, γ_f) at the switch, or the interpolated values if a solve fails.
    """
    k = sw["index"]
    lo, hi = fd.thetadot[k - 1], fd.thetadot[k]
    glo = [fd.theta[k - 1], fd.gamma_b[k - 1], fd.gamma_f[k - 1]]
    lab_lo = fd.label[k - 1]
    fp_mid = None
    try:
        for _ in range(60):
            if abs(hi - lo) < tol:
                break
            mid = 0.5 * (lo + hi)
            fp_mid = symmetric(P, fd.y, fd.xdot, mid, guess=glo, tol=1e-11)
            if (fp_mid.stride.label or "") == lab_lo:
                lo, glo = mid, [fp_mid.state[1], *fp_mid.touchdown]
            else:
                hi = mid
    except _SOLVE_ERRORS:
        return sw["thetadot"], sw["gamma_b"], sw["gamma_f"]
    return 0.5 * (lo + hi), glo[1], glo[2]


# ---------------------------------------------------------------------------------------------
# Scout II: search for symmetric fixed points off the main branch
# ---------------------------------------------------------------------------------------------
def scan_symmetric(P: ReturnMap, y, xdot, thetadot, gb_deg=SCAN_GB_DEG, gf_deg=SCAN_GF_DEG,
                   step_deg=2.5, threshold=0.5):
    """Search the symmetric fixed points at (y, ẋ, θ̇) over a grid of touchdown angles.

    At θ = 0 the residual of Eqs. (4.3)-(4.4), r = (θ', θ̇' − θ̇, γ_b + γ_f^lo, γ_f + γ_b^lo),
    is evaluated on the grid; Newton's method (:func:`~stridemap.solvers.fixedpoint.symmetric`,
    θ free) starts from every grid point where ‖r‖ is a local minimum below ``threshold``.
    Returns a dict: solutions (list of dicts: gamma_b, gamma_f, theta, label, rho, stable,
    full_residual, energy), grid size, admissible grid points, Newton starts.
    """
    gb = np.arange(gb_deg[0], gb_deg[1] + 1e-9, step_deg) * DEG
    gf = np.arange(gf_deg[0], gf_deg[1] + 1e-9, step_deg) * DEG
    x = np.array([y, 0.0, xdot, thetadot])
    R = np.full((gb.size, gf.size), np.inf)
    for i, a in enumerate(gb):
        for j, b in enumerate(gf):
            try:
                s = P.evaluate(x, [a, b], jacobian=False)
            except (StrideError, ValueError):
                continue
            r = np.array([s.next[1], s.next[3] - thetadot, a + s.liftoff[1], b + s.liftoff[0]])
            R[i, j] = float(np.linalg.norm(r))
    starts = []
    for i in range(gb.size):
        for j in range(gf.size):
            v = R[i, j]
            if not v < threshold:
                continue
            nb = R[max(0, i - 1):i + 2, max(0, j - 1):j + 2]
            if v <= nb.min():
                starts.append((gb[i], gf[j]))
    sols = []
    for a, b in starts:
        try:
            fp = symmetric(P, y, xdot, thetadot, guess=[0.0, a, b], tol=1e-11)
        except _SOLVE_ERRORS:
            continue
        if abs(fp.state[3] - thetadot) > 1e-9:
            continue
        if any(max(abs(fp.touchdown[0] - s["gamma_b"]), abs(fp.touchdown[1] - s["gamma_f"])) < 1e-6
               for s in sols):
            continue
        sols.append(dict(gamma_b=float(fp.touchdown[0]), gamma_f=float(fp.touchdown[1]),
                         theta=float(fp.state[1]), label=fp.stride.label or "+".join(fp.stride.sequence),
                         rho=fp.stability.spectral_radius, stable=fp.stability.stable,
                         full_residual=fp.full_residual, energy=fp.energy))
    return dict(y=y, xdot=xdot, thetadot=thetadot, solutions=sols, grid=int(R.size),
                admissible=int(np.isfinite(R).sum()), starts=len(starts), step_deg=step_deg,
                gb_deg=gb_deg, gf_deg=gf_deg)


def classify_solutions(P: ReturnMap, fd: FamilyData, scan, tol=1e-6):
    """Match each scan solution to a segment of the traced family ``fd`` (or to none).

    Adds ``segment`` (index into ``fd.segments()`` or None) and ``branch`` (0 = the branch
    from the pronk, 1 = after the first fold, ...; None when not on the traced family).
    """
    segs = fd.segments()
    members = []
    for si, seg in enumerate(segs):
        fp = member_at(P, fd, seg, scan["thetadot"])
        if fp is not None:
            members.append((si, fp))
    for s in scan["solutions"]:
        s["segment"], s["branch"] = None, None
        for si, fp in members:
            if max(abs(fp.touchdown[0] - s["gamma_b"]), abs(fp.touchdown[1] - s["gamma_f"])) < tol:
                s["segment"] = s["branch"] = si
                break
    return scan


def branch_through(P: ReturnMap, y, xdot, thetadot, guess, thetadot_max_deg=2000.0, step_max=0.1,
                   max_points=1500):
    """The branch through the symmetric fixed point (θ̇; guess = (θ, γ_b, γ_f)), both directions.

    Pseudo-arclength continuation (:func:`~stridemap.solvers.continuation.symmetric_family` started
    at the point), so folds are passed. Returns [towards larger θ̇, towards smaller θ̇] as
    :class:`FamilyData`.
    """
    start = (*np.asarray(guess, float), float(thetadot))
    return [FamilyData.from_family(symmetric_family(P, y, xdot, start=start, direction=dr,
                                                    thetadot_max=thetadot_max_deg * DEG, step_max=step_max,
                                                    max_points=max_points))
            for dr in (1, -1)]


def on_family(P: ReturnMap, fd: FamilyData, thetadot, gamma_b, gamma_f, tol=1e-6):
    """Whether the symmetric fixed point (θ̇, γ_b, γ_f) lies on a segment of the family ``fd``."""
    for seg in fd.segments():
        fp = member_at(P, fd, seg, thetadot)
        if fp is not None and max(abs(fp.touchdown[0] - gamma_b), abs(fp.touchdown[1] - gamma_f)) < tol:
            return True
    return False


# ---------------------------------------------------------------------------------------------
# Scout II: stability along families and the onset speed
# ---------------------------------------------------------------------------------------------
def min_radius(P: ReturnMap, y, xdot, subset=None, thetadot_max_deg=600.0, step_max=0.1):
    """Smallest spectral radius along the family at (y, ẋ) on the branch from the pronk.

    ``subset="double_stance"`` restricts to members with the double-stance sequence of
    Fig. 2.4 (the only one the thesis's code followed, Section 3.4.1). The family minimum is
    refined by a bounded scalar minimisation in θ̇; at the edge of the subset the value at
    the sequence switch (bisected) is used. Returns a dict (rho, thetadot, gamma_b, gamma_f,
    label, at_switch, n_points) — rho is ``inf`` if the family has no member in the subset.
    """
    from scipy.optimize import minimize_scalar

    fd = family(P, y, xdot, thetadot_max_deg, step_max)
    m = fd.branch() == 0
    if subset is not None:
        m &= np.array([lab == subset for lab in fd.label])
    if not m.any():
        return dict(rho=math.inf, thetadot=math.nan, gamma_b=math.nan, gamma_f=math.nan, label=None,
                    at_switch=False, n_points=fd.n, y=y, xdot=xdot)
    idx = np.where(m)[0]
    k = int(idx[np.argmin(fd.rho[idx])])
    best = dict(rho=float(fd.rho[k]), thetadot=float(fd.thetadot[k]), gamma_b=float(fd.gamma_b[k]),
                gamma_f=float(fd.gamma_f[k]), label=fd.label[k], at_switch=False, n_points=fd.n, y=y, xdot=xdot)
    lo_i, hi_i = max(0, k - 1), min(fd.n - 1, k + 1)
    edge = None
    if subset is not None:
        for sw in fd.switches:
            if sw["index"] in (k + 1,) and sw["frm"] == subset:
                edge = sw
            if sw["index"] == k and sw["to"] == subset:
                edge = sw
    if edge is not None:
        thd, gb, gf = sequence_switch_refined(P, fd, edge, tol=1e-8)
        # the subset side of the switch
        side = -1e-7 if edge["frm"] == subset else 1e-7
        try:
            fp = symmetric(P, y, xdot, thd + side, guess=[0.0, gb, gf], tol=1e-11)
            if fp.stride.label == subset and fp.stability.spectral_radius < best["rho"]:
                best.update(rho=fp.stability.spectral_radius, thetadot=float(fp.state[3]),
                            gamma_b=float(fp.touchdown[0]), gamma_f=float(fp.touchdown[1]),
                            label=fp.stride.label, at_switch=True)
        except _SOLVE_ERRORS:
            pass
    if lo_i < k < hi_i:
        guess0 = [fd.theta[k], fd.gamma_b[k], fd.gamma_f[k]]
        cache = {}

        def obj(w):
            try:
                fp = symmetric(P, y, xdot, w, guess=guess0, tol=1e-11)
            except _SOLVE_ERRORS:
                return 1e9
            if subset is not None and fp.stride.label != subset:
                return 1e9
            cache[w] = fp
            return fp.stability.spectral_radius
        a, b = sorted((fd.thetadot[lo_i], fd.thetadot[hi_i]))
        r = minimize_scalar(obj, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
        if r.fun < best["rho"] and r.x in cache:
            fp = cache[r.x]
            best.update(rho=float(r.fun), thetadot=float(fp.state[3]), gamma_b=float(fp.touchdown[0]),
                        gamma_f=float(fp.touchdown[1]), label=fp.stride.label, at_switch=False)
    return best


def stability_onset(P: ReturnMap, y, lo, hi, subset=None, xtol=1e-3):
    """Speed ẋ in [lo, hi] where the smallest spectral radius along the family reaches 1 (brentq)."""
    from scipy.optimize import brentq

    f = lambda v: min_radius(P, y, v, subset)["rho"] - 1.0
    flo, fhi = f(lo), f(hi)
    if not (flo > 0 > fhi):
        return dict(y=y, subset=subset, xdot=math.nan, bracket=(lo, hi), f=(flo, fhi))
    v = brentq(f, lo, hi, xtol=xtol)
    at = min_radius(P, y, v, subset)
    return dict(y=y, subset=subset, xdot=float(v), bracket=(lo, hi), f=(flo, fhi), at=at)


# ---------------------------------------------------------------------------------------------
# Parallel tasks: one ReturnMap per worker process
# ---------------------------------------------------------------------------------------------
def _map(name):
    return shared_map(name)


def _scout2():
    return _map("scout2")


def task_family(y, xdot, thetadot_max_deg=600.0, step_max=0.05, max_points=400):
    return family(_scout2(), y, xdot, thetadot_max_deg, step_max, max_points)


def task_scan(y, xdot, thetadot, step_deg=2.5, gb_deg=SCAN_GB_DEG, gf_deg=SCAN_GF_DEG):
    return scan_symmetric(_scout2(), y, xdot, thetadot, gb_deg=gb_deg, gf_deg=gf_deg, step_deg=step_deg)


def task_min_radius(y, xdot, subset=None):
    return min_radius(_scout2(), y, xdot, subset)


def task_onset(y, lo, hi, subset=None):
    return stability_onset(_scout2(), y, lo, hi, subset)


def task_branch(y, xdot, thetadot, guess, step_max=0.1, max_points=1500):
    return branch_through(_scout2(), y, xdot, thetadot, guess, step_max=step_max, max_points=max_points)


def task_slip_curve(v0, dv=0.01):
    return slip_energy_curve(_map("slip"), v0, dv=dv)


def task_slip_sim(v0, gammas_deg):
    return slip_simulated_curve(_map("slip"), v0, np.asarray(gammas_deg, float))


#: Task kinds for :func:`task` (what :func:`run_tasks` sends to the workers).
TASKS = {"family": task_family, "scan": task_scan, "min_radius": task_min_radius, "onset": task_onset,
         "branch": task_branch, "slip_curve": task_slip_curve, "slip_sim": task_slip_sim}
#: Rough relative cost of each kind, for scheduling the longest first.
_COST = {"family": 3.0, "scan": 2.0, "min_radius": 2.5, "onset": 25.0, "branch": 10.0, "slip_curve": 1.5,
         "slip_sim": 0.3}


def task(kind, *args):
    """Run the task ``kind`` (a key of :data:`TASKS`) in this process's maps."""
    return TASKS[kind](*args)


def run_calls(calls, jobs=2, desc="tasks", progress=True):
    """Run ``[(kind, args), ...]`` with :func:`run_tasks`, the most expensive first; results in order."""
    def cost(c):
        kind, args = c
        w = _COST[kind]
        if kind == "family":
            w *= (args[2] / 600.0) * (0.05 / args[3]) if len(args) >= 4 else 1.0
        return w
    order = sorted(range(len(calls)), key=lambda i: -cost(calls[i]))
    res = run_tasks(task, [(calls[i][0], *calls[i][1]) for i in order], jobs=jobs, desc=desc, progress=progress)
    out = [None] * len(calls)
    for j, i in enumerate(order):
        out[i] = res[j]
    return out


def run_tasks(fn, arglist, jobs=2, desc="tasks", progress=True):
    """Run ``fn(*args)`` for every ``args`` in ``arglist``; results in input order.

    ``jobs > 1`` uses worker processes (spawned; each builds its own compiled map).
    A tqdm bar on stderr counts finished tasks.
    """
    from tqdm import tqdm

    arglist = [tuple(a) for a in arglist]
    out = [None] * len(arglist)
    bar = tqdm(total=len(arglist), desc=desc, unit="task", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)
    try:
        if jobs <= 1 or len(arglist) <= 1:
            for i, a in enumerate(arglist):
                out[i] = fn(*a)
                bar.update(1)
        else:
            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(jobs, len(arglist)), mp_context=ctx) as ex:
                futs = {ex.submit(fn, *a): i for i, a in enumerate(arglist)}
                for fut in as_completed(futs):
                    out[futs[fut]] = fut.result()
                    bar.update(1)
    finally:
        bar.close()
    return out
