"""Rough ground for the closed loop: steps, random terrain, survival limits.

The ground height h_{n,i} [m] under leg i at the touchdown of stride n is an input of the map
(``ReturnMap.evaluate(x, u, ground=h)``, exact ∂P/∂h = ``B_ground``). Heights and the apex
height y are absolute (one vertical reference, the flat ground at 0), so the massless-leg
template conserves its energy E (Eq. 4.9) over any terrain; what a step changes is the energy
*relative to the ground*: after the level drops by |Δ| the gait has m g |Δ| more of it.

Definitions
-----------
Models with rough ground (:func:`rough_ground_refusal`)
    A stride starts at the flight apex and each leg touches down once, at its own touchdown
    angle, onto the ground height under it: the heights h_n are one per leg and per stride. A
    walker (``biped_walk``) is refused, with that reason: its legs share one touchdown angle and
    its stride starts at a section in stance (the vertical leg), with a toe already on the ground
    whose height a step would move under the leg mid-stance; no step of its level is defined.
Step of Δ (:func:`step_ground`)
    The terrain level changes by Δ under both legs at stride 0 and stays there:
    h_n = (Δ, …, Δ) for every n ≥ 0 (Δ < 0 a step down, Δ > 0 a step up), from the fixed
    point's apex x* (above the old level 0).
Survives k strides
    :func:`~stridemap.control.closedloop.simulate` completes k strides: no
    :class:`~stridemap.errors.StrideError` (toe stub, pitch-over, no apex, …), no inadmissible
    apex or input, no deadbeat solve that fails. No bound on the state is imposed: on the new
    level the touchdown angles cannot restore the old energy (Eq. 4.11), so a controller can at
    best settle on a gait of the new relative energy; the result reports where it went
    (:attr:`StepLimit` ``settled``).
Step limit (:func:`step_limit`)
    The largest |Δ| in one direction that survives k strides, located from Δ = 0 by doubling
    |Δ| from ``start`` until a failure (or ``max_height``), then bisection between the last
    survivor and the first failure to ``resolution``. Survival need not be monotone in Δ: the
    limit is the edge of the surviving interval that contains the doubling sequence's
    survivors (a failing island between two doubling steps would not be seen).
Random terrain (:class:`RandomTerrain`)
    Every touchdown's ground height drawn i.i.d. around the level 0, per leg and per stride:
    normal N(0, σ²) or uniform on [−√3 σ, √3 σ] (the same σ). Run r draws from
    ``numpy.random.default_rng([seed, r])``, so every run is reproducible on its own and the
    fraction of N runs that survive 100 strides (:func:`random_survival`) is a fixed number for
    a fixed seed.

Linear prediction (:func:`terrain_covariance`)
    For a linear controller u = u* − K(x − x*) blind to the terrain, the apex deviation obeys
    Δx_{n+1} = (A − BK) Δx_n + B_h h_n to first order (Eq. 4.8 with the terrain column B_h). On
    the energy level (z = TΔx, B_h keeps E: ∇Eᵀ B_h = 0) the stationary covariance under i.i.d.
    heights of variance σ² is the solution Σ_z of Σ_z = Ā_cl Σ_z Ā_clᵀ + σ² T B_h B_hᵀ Tᵀ (discrete
    Lyapunov); Σ_x = V Σ_z Vᵀ. Valid for small σ; the tests compare it with the simulation.

Example
-------
>>> import numpy as np
>>> from stridemap import ReturnMap
>>> from stridemap.control import PassiveController
>>> P = ReturnMap("slip", compiled=False)
>>> step_ground(-0.05, 3, P.nu)[:, 0].tolist()
[-0.05, -0.05, -0.05]
>>> RandomTerrain(0.01, seed=1).heights(0, 2, 2).shape
(2, 2)
"""
from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .closedloop import ClosedLoopRun, simulate
from .energy import energy_level
from .linear import LinearController
from ..core.returnmap import ReturnMap
from ..core.mapcache import shared_map

__all__ = ["rough_ground_refusal", "check_rough_ground", "step_ground", "RandomTerrain", "StepLimit", "step_limit",
           "step_survival", "RandomSurvival", "random_survival", "terrain_covariance"]


def rough_ground_refusal(model) -> str | None:
    """Why steps and random terrain are not defined for ``model`` (one line), or None where they are:
    a model whose stride starts at the flight apex with one touchdown angle per leg (see the
    module docstring).

    >>> from stridemap.core.model import get_model
    >>> rough_ground_refusal(get_model("scout2")) is None
    True
    """
    why = []
    if len(model.input_names) != model.nlegs:
        why.append(f"its {model.nlegs} legs share {len(model.input_names)} touchdown angle(s)")
    if model.general:
        why.append(f"its stride starts at the section {model.gait.section.event}, not at the flight apex, with a "
                   f"toe already on the ground that a step would move mid-stance")
    if not why:
        return None
    return (f"rough ground (a step or random terrain) is not defined for {model.name}: {' and '.join(why)}; it is "
            f"defined for a stride from the flight apex in which every leg touches down at its own touchdown angle "
            f"onto its own ground height")


def check_rough_ground(P) -> None:
    """Raise ValueError with :func:`rough_ground_refusal` of ``P``'s model where rough ground is not
    defined for it."""
    why = rough_ground_refusal(P.model)
    if why is not None:
        raise ValueError(why)


def _check_strides(strides):
    if isinstance(strides, bool) or not isinstance(strides, (int, np.integer)) or strides < 1:
        raise ValueError(f"strides must be a positive integer (the k strides to survive), got {strides!r}")
    return int(strides)


def step_ground(delta: float, strides: int, nu: int) -> np.ndarray:
    """The heights of a step of ``delta`` [m] from stride 0 on: ``strides`` × ``nu``, all ``delta``."""
    if isinstance(delta, bool) or not isinstance(delta, (int, float, np.floating)) or not math.isfinite(delta):
        raise ValueError(f"step height must be a finite number [m], got {delta!r}")
    if isinstance(nu, bool) or not isinstance(nu, (int, np.integer)) or nu < 1:
        raise ValueError(f"nu must be a positive integer (legs), got {nu!r}")
    return np.full((_check_strides(strides), int(nu)), float(delta))


@dataclass(frozen=True)
class RandomTerrain:
    """I.i.d. ground heights around the level 0: ``sigma`` [m] (standard deviation, ≥ 0),
    ``distribution`` ``"normal"`` (N(0, σ²)) or ``"uniform"`` (on [−√3σ, √3σ]), ``seed`` (int ≥ 0).

    Example
    -------
    >>> t = RandomTerrain(0.02, seed=3)
    >>> bool(np.array_equal(t.heights(5, 10, 2), t.heights(5, 10, 2)))
    True
    """

    sigma: float
    seed: int = 0
    distribution: str = "normal"

    def __post_init__(self):
        s = self.sigma
        if isinstance(s, bool) or not isinstance(s, (int, float, np.floating)) or not (0 <= s < 0.3):
            raise ValueError(f"sigma must be a standard deviation in [0, 0.3) m, got {s!r}")
        object.__setattr__(self, "sigma", float(s))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.distribution not in ("normal", "uniform"):
            raise ValueError(f"distribution must be 'normal' or 'uniform', got {self.distribution!r}")

    def heights(self, run: int, strides: int, nu: int) -> np.ndarray:
        """Run ``run``'s heights: ``strides`` × ``nu`` [m], from ``default_rng([seed, run])``."""
        rng = np.random.default_rng([int(self.seed), int(run)])
        if self.distribution == "normal":
            return rng.normal(0.0, self.sigma, (int(strides), int(nu)))
        a = math.sqrt(3.0) * self.sigma
        return rng.uniform(-a, a, (int(strides), int(nu)))


@dataclass(frozen=True)
class StepLimit:
    """The located step limit in one ``direction`` (``"down"`` | ``"up"``) for ``strides`` = k.

    ``limit`` [m]: the largest |Δ| found to survive; ``failed`` [m]: the smallest |Δ| found to
    fail (None: survived up to ``max_height``), with its ``failure`` class and ``failure_stride``;
    ``settled``: the last apex state of the run at ``limit`` (SI); ``simulations``: closed-loop
    runs used; ``resolution`` [m]: failed − limit at the end (≤ the requested resolution)."""

    direction: str
    strides: int
    limit: float
    failed: float | None
    failure: str | None
    failure_stride: int | None
    settled: np.ndarray
    simulations: int
    resolution: float


def step_survival(P: ReturnMap, controller, x0, strides: int, delta: float) -> ClosedLoopRun:
    """The closed loop over a step of ``delta`` (see the module docstring) for ``strides``."""
    check_rough_ground(P)
    k = _check_strides(strides)
    return simulate(P, controller, x0, k, ground=step_ground(delta, k, P.nu))


def step_limit(P: ReturnMap, controller, x0, strides: int, direction: str, *, start: float = 0.002,
               max_height: float = 0.16, resolution: float = 2.5e-4) -> StepLimit:
    """Largest step down (``direction="down"``) or up (``"up"``) survived for ``strides`` strides.

    Doubling |Δ| = start, 2·start, … up to ``max_height`` [m] until a run fails, then bisection
    to ``resolution`` [m] (see the module docstring). Δ = 0 is tried first: a gait that does not
    survive k strides on flat ground has limit 0.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.control import PassiveController
    >>> P = ReturnMap("slip", compiled=False)
    >>> lim = step_limit(P, PassiveController(np.deg2rad([28.8678])), [1.0, 7.0], 2, "up",
    ...                  start=0.05, max_height=0.4, resolution=0.05)
    >>> lim.failure is not None and lim.limit < lim.failed
    True
    """
    check_rough_ground(P)
    k = _check_strides(strides)
    if direction not in ("down", "up"):
        raise ValueError(f"direction must be 'down' or 'up', got {direction!r}")
    l0 = float(P.params.l0)
    for name, v in (("start", start), ("max_height", max_height), ("resolution", resolution)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < l0):
            raise ValueError(f"{name} must be a height in (0, l0 = {l0:g}) m, got {v!r}")
    if start > max_height:
        raise ValueError(f"need start <= max_height, got {start!r} > {max_height!r}")
    sign = -1.0 if direction == "down" else 1.0
    sims = 0

    def run(d):
        nonlocal sims
        sims += 1
        return step_survival(P, controller, x0, k, sign * d)

    r0 = run(0.0)
    if r0.failure is not None:
        return StepLimit(direction, k, 0.0, 0.0, r0.failure, r0.failure_stride, r0.states[-1], sims, 0.0)
    lo, lo_run, hi, hi_run = 0.0, r0, None, None
    d = float(start)
    while True:
        r = run(d)
        if r.failure is None:
            lo, lo_run = d, r
            if d >= max_height:
                break
            d = min(2 * d, float(max_height))
        else:
            hi, hi_run = d, r
            break
    if hi is None:
        return StepLimit(direction, k, lo, None, None, None, lo_run.states[-1], sims, 0.0)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        r = run(mid)
        if r.failure is None:
            lo, lo_run = mid, r
        else:
            hi, hi_run = mid, r
    return StepLimit(direction, k, lo, hi, hi_run.failure, hi_run.failure_stride, lo_run.states[-1], sims, hi - lo)


# -- random terrain ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class RandomSurvival:
    """Runs over random terrain: ``survived`` (bool per run), ``failure_strides`` (−1 for a
    survivor), ``failures`` (class name → runs), ``fraction`` of runs that survived ``strides``."""

    terrain: RandomTerrain
    strides: int
    survived: np.ndarray
    failure_strides: np.ndarray
    failures: dict = field(default_factory=dict)

    @property
    def fraction(self) -> float:
        return float(np.mean(self.survived)) if self.survived.size else 0.0


def _map(key) -> ReturnMap:
    model, params, tol, compiled = key
    return shared_map(model, params, tol=tol, compiled=compiled)


def _runs(P, controller, x0, terrain, strides, runs):
    out = []
    for r in runs:
        res = simulate(P, controller, x0, strides, ground=terrain.heights(r, strides, P.nu))
        out.append((r, res.failure, -1 if res.failure is None else int(res.failure_stride)))
    return out


def _runs_in_process(key, controller, x0, terrain, strides, runs):
    return _runs(_map(key), controller, x0, terrain, strides, runs)


def random_survival(P: ReturnMap, controller, x0, terrain: RandomTerrain, runs: int, strides: int = 100, *,
                    workers: int = 1, executor=None) -> RandomSurvival:
    """Fraction of ``runs`` closed-loop runs from ``x0`` that survive ``strides`` strides on
    ``terrain`` (run r on ``terrain.heights(r, …)``). ``workers`` > 1: a process pool, each
    process with its own map of the same model, parameters, tolerance and integrator; the
    result is the same as with one worker (each run's heights depend only on (seed, r)).
    ``executor``: a ``concurrent.futures.ProcessPoolExecutor`` to use instead (kept open by the
    caller across calls; its processes keep their maps), split into ``workers`` parts.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.control import PassiveController
    >>> P = ReturnMap("slip", compiled=False)
    >>> s = random_survival(P, PassiveController(np.deg2rad([28.8678])), [1.0, 7.0], RandomTerrain(0.001), 2, 3)
    >>> s.fraction
    1.0
    """
    check_rough_ground(P)
    if not isinstance(terrain, RandomTerrain):
        raise ValueError("terrain must be a RandomTerrain")
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs must be a positive integer, got {runs!r}")
    k = _check_strides(strides)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    x0 = np.asarray(x0, float)
    idx = list(range(int(runs)))
    if (workers == 1 and executor is None) or runs < 2 * workers:
        res = _runs(P, controller, x0, terrain, k, idx)
    else:
        key = (P.model.name, P.params, P.tol, P.compiled)
        parts = [idx[w::workers] for w in range(workers)]
        args = ([key] * workers, [controller] * workers, [x0] * workers, [terrain] * workers, [k] * workers, parts)
        if executor is not None:
            res = [r for part in executor.map(_runs_in_process, *args) for r in part]
        else:
            with ProcessPoolExecutor(max_workers=workers) as ex:
                res = [r for part in ex.map(_runs_in_process, *args) for r in part]
        res.sort()
    survived = np.array([f is None for _, f, _ in res])
    fstride = np.array([s for _, _, s in res], dtype=int)
    names = sorted({f for _, f, _ in res if f is not None})
    return RandomSurvival(terrain, k, survived, fstride, {n: sum(f == n for _, f, _ in res) for n in names})


def terrain_covariance(P: ReturnMap, controller: LinearController, sigma: float) -> np.ndarray:
    """Stationary covariance of the apex deviation Δx (nx × nx, SI²) of a blind linear controller
    under i.i.d. ground heights of standard deviation ``sigma`` [m] per leg (first order; see the
    module docstring). Uses the exact B_h = ∂P/∂h at the fixed point on flat ground.

    Example
    -------
    >>> import numpy as np
    >>> from stridemap import ReturnMap
    >>> from stridemap.solvers.fixedpoint import fixed_touchdown
    >>> from stridemap.control import lqr
    >>> P = ReturnMap("scout2", compiled=False)
    >>> fp = fixed_touchdown(P, np.deg2rad([16, 12]), [0.38, 0, 1.4, 2.0944])
    >>> S = terrain_covariance(P, lqr(P, fp.state, fp.touchdown), 0.001)
    >>> S.shape, bool(np.all(np.diag(S) > 0))
    ((4, 4), True)
    """
    check_rough_ground(P)
    if not isinstance(controller, LinearController):
        raise ValueError("terrain_covariance needs a LinearController (lqr or place)")
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not (0 <= sigma < 0.3):
        raise ValueError(f"sigma must be a standard deviation in [0, 0.3) m, got {sigma!r}")
    x, u = controller.state_ref, controller.input_ref
    s = P.evaluate(x, u, jacobian=True, ground=np.zeros(P.nu))
    Acl = controller.closed_loop_matrix(s.A, s.B)
    if controller.energy_level:
        T, V = controller.coordinate_map, controller.basis
        g = energy_level(P, x).gradient
        leak = float(np.max(np.abs(g @ s.B_ground))) / max(1.0, float(np.max(np.abs(g))))
        if leak > 1e-6:
            raise ValueError(f"the terrain changes the energy (|∇Eᵀ B_h| = {leak:.3g}): the energy-level "
                             "prediction does not apply to this map")
    else:
        T = V = np.eye(x.size)
    Ab, G = T @ Acl @ V, T @ s.B_ground
    if np.max(np.abs(np.linalg.eigvals(Ab))) >= 1:
        raise ValueError("the closed loop is not stable on the energy level: no stationary covariance")
    Sz = sla.solve_discrete_lyapunov(Ab, float(sigma) ** 2 * (G @ G.T))
    return V @ Sz @ V.T
