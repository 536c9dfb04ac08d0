"""An independent implementation of the bipedal spring-mass runner's step map (tests only).

Seyfarth, Geyer, Günther & Blickhan (2002), J. Biomech. 35:649: a point mass m at (x, y) on a
massless leg spring (rest length l0, stiffness k) under gravity g, the legs taking turns. Written
from the model's description alone, with plain ``scipy.integrate.solve_ivp`` (DOP853) for the
stance and closed forms for the flights; it shares no code with stridemap (no events, no return
map, no generated equations), so agreement with ``stridemap.ReturnMap("biped_run")`` checks the
whole pipeline (template, derivation, the apex section naming the leg that steps next, cycling,
relabelling) and finite differences of this map check its A and B.

One step, from the flight apex (y, ẋ) with the stepping leg held at γ from the vertical:

* flight down to touchdown at y_td = l0 cos γ: ẏ_td = −√(2 g (y − y_td)), ẋ unchanged, the toe
  l0 sin γ ahead of the mass (y ≤ y_td at the apex is refused: the toe would start in the ground);
* stance: the leg of length l = |(x − x_toe, y)| pushes with k (l0 − l) along itself,
  m ẍ = F (x − x_toe)/l, m ÿ = F y/l − m g, until l grows back to l0 (lift-off);
* flight up to the apex: y' = y_lo + ẏ_lo²/(2 g), ẋ' = ẋ_lo (ẏ_lo ≤ 0 is refused: no apex
  follows before the other leg would land).

The other leg swings forward during the flight and lands only after the next apex, which is the
next step's: the apex state (y, ẋ) needs no relabelling, so the map is (y', ẋ').
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

RTOL = ATOL = 1e-13


class PeerStepError(RuntimeError):
    """The step is not a running step (toe in the ground at the apex, lift-off descending, a fall)."""


@dataclass(frozen=True)
class PeerStep:
    next: np.ndarray        # (y, xdot) at the next apex
    stride_time: float      # [s]
    liftoff_angle: float    # [rad], from the vertical, negative with the toe behind the hip


@dataclass(frozen=True)
class PeerRunner:
    m: float = 80.0
    l0: float = 1.0
    k: float = 20000.0
    g: float = 9.81

    def energy(self, s):
        y, xd = s
        return 0.5 * self.m * xd ** 2 + self.m * self.g * y

    def step(self, s, gamma) -> PeerStep:
        m, k, l0, g = self.m, self.k, self.l0, self.g
        y0, xd0 = (float(v) for v in s)
        y_td = l0 * math.cos(gamma)
        if y0 <= y_td:
            raise PeerStepError(f"apex {y0} at or below the touchdown height {y_td}")
        t_fall = math.sqrt(2 * (y0 - y_td) / g)
        z0 = [-l0 * math.sin(gamma), y_td, xd0, -g * t_fall]   # x relative to the toe

        def f(t, z):
            x, y, xd, yd = z
            l = math.hypot(x, y)
            F = k * (l0 - l) / (m * l)
            return [xd, yd, F * x, F * y - g]

        def liftoff(t, z):
            return math.hypot(z[0], z[1]) - l0
        liftoff.terminal, liftoff.direction = True, 1

        def fall(t, z):
            return z[1]
        fall.terminal, fall.direction = True, -1
        # the leg is at l0 at touchdown: start the lift-off event after the leg has compressed
        sol = solve_ivp(f, (0.0, 5.0), z0, method="DOP853", rtol=RTOL, atol=ATOL, events=(liftoff, fall),
                        dense_output=False, first_step=1e-6)
        if sol.t_events[0].size == 0:
            raise PeerStepError("no lift-off (the mass fell)")
        t_st = float(sol.t_events[0][0])
        x, y, xd, yd = sol.y_events[0][0]
        if yd <= 0:
            raise PeerStepError(f"lift-off descending (ydot = {yd})")
        t_up = yd / g
        return PeerStep(next=np.array([y + yd ** 2 / (2 * g), xd]), stride_time=t_fall + t_st + t_up,
                        liftoff_angle=math.atan2(-x, y))   # x_hip = x_toe − l sin γ

    def map(self, s, gamma) -> np.ndarray:
        return self.step(s, gamma).next

    def jacobians(self, s, gamma, h=1e-6):
        """A = ∂P/∂x and B = ∂P/∂γ by central differences of this map (step h)."""
        s = np.asarray(s, float)
        A = np.column_stack([(self.map(s + h * e, gamma) - self.map(s - h * e, gamma)) / (2 * h)
                             for e in np.eye(2)])
        B = (self.map(s, gamma + h) - self.map(s, gamma - h)) / (2 * h)
        return A, B[:, None]
