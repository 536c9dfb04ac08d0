"""An independent implementation of the bipedal spring-mass walker's step map (tests only).

Geyer, Seyfarth & Blickhan (2006), Proc. R. Soc. B 273:2861: a point mass m at (x, y) on two
massless leg springs (rest length l0, stiffness k) under gravity g. Written from the model's
description alone, with plain ``scipy.integrate.solve_ivp`` (DOP853) and event functions; it
shares no code with stridemap (no events, no return map, no generated equations), so agreement
with ``stridemap.ReturnMap("biped_walk")`` is a check of the whole pipeline (template, derivation,
phases, event logic, relabelling) and finite differences of this map check its A and B.

The step, from vertical orientation of the single stance leg L (toe at x = 0, so x = 0, y < l0):

* stance forces: a leg with toe at x_t, length l = |(x − x_t, y)| < l0 pushes the mass with
  k (l0 − l) along the leg: m ẍ = Σ F (x − x_t)/l, m ÿ = Σ F y/l − m g;
* the swing leg R is held at γ from the vertical, toe ahead; it touches down when y falls to
  l0 cos γ (toe at x + l0 sin γ);
* a stance leg lifts off when its length grows back to l0;
* walking: R touchdown, double support, L lift-off, R single support until x = x_toe,R
  (increasing x); running: L lift-off, flight, R touchdown, R single support until vertical.

After L lifts off it swings to γ again and may touch down once its hip is above l0 cos γ (at
once if it is at lift-off or at R's touchdown after a flight, else after y rises through that
height); should it touch down before R is vertical, or R lift off first, or the mass fall, the
step is refused (:class:`PeerStepError`).
The section state (y, ẋ, ẏ) needs no relabelling in these coordinates (it is relative to the
stance toe), so the map is the state at R's vertical orientation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

RTOL = ATOL = 1e-12
MAX_STEP = 2e-3   # [s]


class PeerStepError(RuntimeError):
    """The step left the walking/running sequences this peer covers."""


@dataclass(frozen=True)
class PeerStep:
    next: np.ndarray        # (y, xdot, ydot) at R's vertical orientation
    stride_time: float      # [s]
    sequence: tuple         # event names in order
    step_length: float      # toe to toe [m]


@dataclass(frozen=True)
class PeerWalker:
    m: float = 80.0
    l0: float = 1.0
    k: float = 20000.0
    g: float = 9.81
    t_max: float = 4.0

    def energy(self, s):
        y, xd, yd = s
        return 0.5 * self.m * (xd ** 2 + yd ** 2) + self.m * self.g * y + 0.5 * self.k * (self.l0 - y) ** 2

    def _rhs(self, toes):
        m, k, l0, g = self.m, self.k, self.l0, self.g

        def f(t, z):
            x, y, xd, yd = z
            ax, ay = 0.0, -g
            for xt in toes:
                dx = x - xt
                l = math.hypot(dx, y)
                F = k * (l0 - l)
                ax += F * dx / (l * m)
                ay += F * y / (l * m)
            return [xd, yd, ax, ay]
        return f

    def _phase(self, z0, t0, toes, events):
        """Integrate with the stance legs at ``toes`` until the first of ``events`` (name -> (fun, direction))."""
        names = list(events)
        evs = []
        for n in names:
            fun, d = events[n]
            e = (lambda fun: (lambda t, z: fun(z)))(fun)
            e.terminal, e.direction = True, d
            evs.append(e)
        fall = lambda t, z: z[1] - 1e-3  # noqa: E731
        fall.terminal, fall.direction = True, -1
        # a step cap: a flight's parabola is integrated exactly in one long step, which would step
        # over a touchdown height the hip rises above and falls below again within it
        sol = solve_ivp(self._rhs(toes), (t0, self.t_max), z0, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=evs + [fall], max_step=MAX_STEP)
        hits = [(sol.t_events[i][0], names[i]) for i in range(len(names)) if len(sol.t_events[i])]
        if len(sol.t_events[-1]) or not hits:
            raise PeerStepError(f"no event among {names} before t_max or a fall (toes {toes})")
        t, name = min(hits)
        i = names.index(name)
        return t, np.asarray(sol.y_events[i][0], float), name

    def step(self, state, gamma):
        y, xd, yd = map(float, state)
        l0 = self.l0
        y_td = l0 * math.cos(gamma)
        leg = lambda xt: (lambda z: math.hypot(z[0] - xt, z[1]) - l0)  # noqa: E731
        td = lambda z: z[1] - y_td  # noqa: E731
        z = np.array([0.0, y, xd, yd])
        seq = []
        # single support on L (toe at 0): R touchdown or L lift-off
        t, z, e = self._phase(z, 0.0, [0.0], {"right_touchdown": (td, -1), "left_liftoff": (leg(0.0), +1)})
        seq.append(e)
        if e == "right_touchdown":
            xr = z[0] + l0 * math.sin(gamma)
            t, z, e = self._phase(z, t, [0.0, xr], {"left_liftoff": (leg(0.0), +1), "right_liftoff": (leg(xr), +1)})
            if e != "left_liftoff":
                raise PeerStepError(f"{e} in double support")
            seq.append(e)
        else:  # flight
            t, z, e = self._phase(z, t, [], {"right_touchdown": (td, -1)})
            xr = z[0] + l0 * math.sin(gamma)
            seq.append(e)
        # single support on R until vertical. L swings forward to gamma; it can touch down only once
        # its hip is above its touchdown height (at once if it is, else after y rises through it)
        vert = lambda z: z[0] - xr  # noqa: E731
        ends = {"right_vertical": (vert, +1), "right_liftoff": (leg(xr), +1)}
        if z[1] <= y_td + 1e-9:
            t, z, e = self._phase(z, t, [xr], {**ends, "left_rises": (td, +1)})
            if e == "left_rises":
                e = None
        else:
            e = None
        if e is None:
            t, z, e = self._phase(z, t, [xr], {**ends, "left_touchdown": (td, -1)})
        if e != "right_vertical":
            raise PeerStepError(f"{e} before right_vertical")
        seq.append(e)
        return PeerStep(next=np.array([z[1], z[2], z[3]]), stride_time=float(t), sequence=tuple(seq),
                        step_length=float(xr))

    def __call__(self, state, gamma):
        return self.step(state, gamma).next

    def jacobians(self, state, gamma, h=1e-6):
        """A = dP/dx, B = dP/dγ by central differences of this peer map."""
        x = np.asarray(state, float)
        A = np.column_stack([(self(x + h * e, gamma) - self(x - h * e, gamma)) / (2 * h) for e in np.eye(3)])
        B = ((self(x, gamma + h) - self(x, gamma - h)) / (2 * h)).reshape(3, 1)
        return A, B

    def speed_at(self, y, E):
        v2 = 2 * (E - self.m * self.g * y - 0.5 * self.k * (self.l0 - y) ** 2) / self.m
        return math.sqrt(v2) if v2 > 0 else None

    def symmetric_fixed_points(self, gamma, E, ys):
        """Symmetric fixed points (ẏ = 0 at vertical, on the energy level E): sign changes of the next
        ẏ over the scan heights ``ys``, each refined by Brent's method in y. Returns the states."""
        from scipy.optimize import brentq

        def r(y):
            return self((y, self.speed_at(y, E), 0.0), gamma)[2]
        out, prev = [], None
        for y in ys:
            v = self.speed_at(y, E)
            try:
                val = r(y) if v is not None else None
            except PeerStepError:
                val = None
            if val is not None and prev is not None and np.sign(val) != np.sign(prev[1]):
                try:
                    ys_ = brentq(r, prev[0], y, xtol=1e-14, rtol=1e-14)
                    out.append(np.array([ys_, self.speed_at(ys_, E), 0.0]))
                except PeerStepError:
                    pass
            prev = (y, val) if val is not None else None
        return out
