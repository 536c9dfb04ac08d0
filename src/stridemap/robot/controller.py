"""The Scout II bounding controller (thesis Section 1.4; its refs. [55], [57], [78]).

Each leg is controlled on its own, with no body-state feedback:

* **flight**: the leg is servoed to its touchdown angle. Massless legs are simply placed there
  at touchdown: the absolute touchdown angle γ_td is the map's input, as for the passive
  template (docs/conventions.md, "States, inputs and angles"). Legs with mass swing there under
  the template's flight servo (its setpoint is the touchdown input), whose command the same
  drive delivers, as on the robot (:meth:`BoundingController.commands`).
* **stance, sweep**: from touchdown the hip sweeps the leg back with a constant commanded
  torque T >= 0 until the leg reaches the sweep-limit angle γ_sweep;
* **stance, coast**: then the torque is removed (commanded torque 0) until lift-off.

Sign conventions: angles are measured from the vertical, positive with the toe ahead of the
hip, so sweeping back makes the angle decrease; the generated equations' hip torque ``tau``
acts on the hip angle φ (γ = φ + θ, power Π = φ̇ τ), so the commanded torque while sweeping
is τ_cmd = −T. The sweep limit is measured, as the robot's hip encoder measures it, relative
to the body: the leg's hip angle φ = γ − θ (``sweep_reference="body"``, default, no body-state
feedback); ``sweep_reference="ground"`` uses the absolute angle γ instead.

The **sweep-limit indicator** h = φ − γ_sweep (or γ − γ_sweep) is > 0 while the leg is still
ahead of the limit and crosses zero downwards when the limit is reached: a zero-crossing event
of the hybrid system, after which the stance is a coast. A leg that touches down already behind
its sweep limit (h <= 0, possible with the body reference while the body pitches) coasts the
whole stance.

The commanded torque goes through the drive (:mod:`stridemap.robot.drive`); the hip receives what
the drive delivers. The controller is validated against its drive: a torque the amplifiers
cannot reach is refused.

Example
-------
>>> import numpy as np
>>> from stridemap.robot.controller import BoundingController, commanded_torque
>>> c = BoundingController(touchdown=np.deg2rad([16, 12]), torque=[10.0, 10.0],
...                        sweep_limit=np.deg2rad([-10, -14]))
>>> c.input_names
('back_touchdown_angle', 'front_touchdown_angle', 'back_torque', 'front_torque', 'back_sweep_limit', 'front_sweep_limit')
>>> commanded_torque(c.torque[0], "sweep"), commanded_torque(c.torque[0], "coast")
(-10.0, 0.0)
>>> round(float(c.sweep_indicator(0, np.deg2rad(5.0), np.deg2rad(1.0))), 6)    # phi = 4 deg, limit -10 deg
0.244346
>>> BoundingController(touchdown=[0.2], torque=[5.0], sweep_limit=[0.3], legs=("leg",))
Traceback (most recent call last):
...
ValueError: controller 'sweep_limit[0]' = 0.3 rad is ahead of the touchdown angle 0.2 rad of leg 'leg': the leg sweeps back (its angle decreases) from touchdown to the sweep limit, so choose sweep_limit < touchdown
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import itertools

import casadi as ca
import numpy as np

from ..core.actuation import Actuation, ActuationField, Flow
from .drive import DriveCoefficients, DriveParams, LegRegime, drive_flags
from ..util.validation import check_real

__all__ = ["BoundingController", "commanded_torque", "sweep_indicator", "MODES", "POLARITY_MARGIN"]

#: [N m] the polarity event of a servoing leg is σ τ_cmd + POLARITY_MARGIN falling through zero:
#: a command that starts at exactly 0 (a leg at its setpoint at rest: σ = +1 there) and turns
#: negative still flips σ, at a torque far below anything the hip feels.
POLARITY_MARGIN = 1e-9

#: The controller's per-leg modes: leg in the air, stance before and after the sweep limit.
MODES = ("flight", "sweep", "coast")


def commanded_torque(torque, mode: str):
    """The commanded hip torque of one leg [N m] in ``mode`` (float or CasADi symbol ``torque``).

    τ_cmd = −T while sweeping (the leg is pushed back, decreasing φ), 0 in coast and in flight
    (massless legs: a flight torque does no work on the body).
    """
    if mode not in MODES:
        raise ValueError(f"controller mode must be one of {', '.join(MODES)}; got {mode!r}")
    return -torque if mode == "sweep" else 0.0 * torque


def sweep_indicator(gamma, theta, sweep_limit, reference: str = "body"):
    """h = (γ − θ) − γ_sweep (``reference="body"``) or γ − γ_sweep (``"ground"``) [rad].

    > 0 while the leg is ahead of its sweep limit; its downward zero crossing is the sweep-limit
    event. Accepts floats and CasADi symbols.
    """
    if reference == "body":
        return gamma - theta - sweep_limit
    if reference == "ground":
        return gamma - sweep_limit
    raise ValueError(f"sweep_reference must be 'body' or 'ground', got {reference!r}")


def _tuple(name, values, n=None):
    try:
        vals = tuple(values)
    except TypeError:
        raise ValueError(f"controller {name!r} must be a sequence with one value per leg, got {values!r}") from None
    if n is not None and len(vals) != n:
        raise ValueError(f"controller {name!r} needs one value per leg ({n}), got {len(vals)}")
    return tuple(check_real(f"{name}[{k}]", v, what="controller") for k, v in enumerate(vals))


@dataclass(frozen=True)
class BoundingController(Actuation):
    """Per-leg touchdown angle, sweep torque and sweep limit, checked against the drive: an
    :class:`~stridemap.core.actuation.Actuation` of any template whose legs declare a hip torque.

    As an actuation (``ReturnMap(model, params, actuation=c)``; the controlled robot's
    :class:`~stridemap.robot.controlled.ControlledMap` is that map) it has

    * inputs (:attr:`input_names`): every leg's touchdown angle, then every leg's torque T, then
      every leg's sweep limit γ_sweep;
    * per leg the flags ``sweep`` (the leg is sweeping: commanded torque −T), ``vlim`` (its drive
      is voltage-limited) and ``drv`` (power flows from the motor to the hip), and the events
      ``sweep`` (the sweep-limit indicator h falls through zero: the torque is removed),
      ``regime`` (the drive's regime indicator ±g falls through zero: current mode ↔
      voltage-limited) and ``flow`` (the power-flow indicator changes sign: driving ↔
      back-driven), armed only while the leg sweeps;
    * the flows ``battery_energy`` (state ``W_el``, [J]), and per leg ``sweep_time``
      (``t_sweep``) and ``limited_time`` (``t_vlim``) [s], besides the engine's hip work and damper
      loss.

    It follows five rules, which a second implementation must follow too:

    1. **Battery energy** is W_el = ∫ V_b i_b dt at the battery terminals, over the whole stride
       (flight included), with the auxiliary load i_aux drawn all the time: i_b = i_aux +
       Σ n i_s of the legs whose drive is on: sweeping, and on legs with mass servoing in the air
       (a coasting leg, and a massless leg in the air, draws nothing).
    2. **The regime is decided afresh** whenever the commands change: right after every
       touchdown, sweep-limit event and lift-off (and the events coinciding with them; on legs
       with mass also at the start apex, at a stop in free flight and where a servo's command
       changes sign), every sweeping or servoing leg's drive is put in the regime its indicators select at that state
       (:meth:`settle`: the regime sets tried with fewer voltage-limited legs first, the first
       consistent one taken; driving where the power-flow indicator is >= 0), not kept from
       before: one leg starting or ending its sweep changes the battery voltage the others see.
    3. **No torque in a stance whose sweep limit is passed at touchdown**: a leg that touches
       down with T = 0, or with h <= 0 (behind its sweep limit, possible with the body
       reference while the body pitches), coasts the whole stance (:meth:`on_touchdown`).
    4. **Re-touch**: after lift-off the leg is held at its lift-off angle until the apex
       (Section 4.2); a lifted-off leg whose hip comes down to l0 cos γ_lo above the ground, or
       that lifts off while its hip descends, ends the stride with an
       :class:`~stridemap.errors.ExtraTouchdownError` (the engine's rule, as for the passive
       map). At lift-off the sweep ends: sweep = vlim = 0, drv = 1; on massless legs the
       amplifier is off, on legs with mass the servo takes over (its polarity σ = sign τ_fl in
       the ``sweep`` flag, its regime settled).
    5. **A switch is taken once**: where a regime or power-flow switch puts the leg in a regime
       that sends its indicator straight back (a hip at φ̇ = 0 whose torque, η or 1/η times the
       motor's, pushes it back to the other side either way: a stall the drive model has no regime
       for), the leg stays in the new regime until that indicator crosses zero from above again.

    A template without pitch has θ = 0: its hip angle is the absolute leg angle, so both sweep
    references give the same map.

    Attributes
    ----------
    touchdown: absolute touchdown angle γ_td per leg [rad], |γ_td| < 90° (the map's input)
    torque: sweep torque T per leg [N m], 0 <= T <= drive.max_hip_torque (commanded τ = −T)
    sweep_limit: sweep-limit angle per leg [rad], |γ_sweep| < 90°, behind the touchdown angle
        (γ_sweep < γ_td) wherever T > 0
    drive: the drive the commands go through (:class:`~stridemap.robot.drive.DriveParams`)
    sweep_reference: ``"body"`` (hip angle φ = γ − θ, default) or ``"ground"`` (γ)
    legs: leg names, for messages and input names (Scout II: back, front)
    """

    touchdown: tuple
    torque: tuple
    sweep_limit: tuple
    drive: DriveParams = field(default_factory=DriveParams)
    sweep_reference: str = "body"
    legs: tuple = ("back", "front")

    def __post_init__(self):
        legs = tuple(str(x) for x in self.legs)
        if not legs:
            raise ValueError("controller needs at least one leg")
        n = len(legs)
        td = _tuple("touchdown", self.touchdown, n)
        T = _tuple("torque", self.torque, n)
        sw = _tuple("sweep_limit", self.sweep_limit, n)
        if not isinstance(self.drive, DriveParams):
            raise ValueError(f"controller 'drive' must be a DriveParams, got {type(self.drive).__name__}")
        if n * self.drive.motors_per_leg > self.drive.n_motors:
            raise ValueError(f"{n} legs × {self.drive.motors_per_leg} motors per leg exceed the {self.drive.n_motors} "
                             "motors on the battery (drive parameter 'n_motors')")
        if self.sweep_reference not in ("body", "ground"):
            raise ValueError(f"controller 'sweep_reference' must be 'body' or 'ground', got {self.sweep_reference!r}")
        tmax = self.drive.max_hip_torque
        for k, leg in enumerate(legs):
            for name, v in (("touchdown", td[k]), ("sweep_limit", sw[k])):
                if not abs(v) < math.pi / 2:
                    raise ValueError(f"controller '{name}[{k}]' = {v!r} rad of leg {leg!r} must be within (-pi/2, pi/2)")
            if T[k] < 0:
                raise ValueError(
                    f"controller 'torque[{k}]' = {T[k]!r} N m of leg {leg!r} must be >= 0: it is the magnitude of "
                    "the backward sweep torque (the commanded hip torque is -torque)")
            if T[k] > tmax:
                d = self.drive
                raise ValueError(
                    f"controller 'torque[{k}]' = {T[k]!r} N m of leg {leg!r} is beyond what the amplifiers can reach: "
                    f"i_max = {d.i_max:g} A gives at most {tmax:.4g} N m per virtual leg "
                    f"({d.motors_per_leg} motors, K_T = {d.K_T:g} N m/A, gear {d.gear_ratio:.4g}, efficiency "
                    f"{d.efficiency:.4g}); lower the torque or change the drive")
            if T[k] > 0 and not sw[k] < td[k]:
                raise ValueError(
                    f"controller 'sweep_limit[{k}]' = {sw[k]!r} rad is ahead of the touchdown angle {td[k]!r} rad of "
                    f"leg {leg!r}: the leg sweeps back (its angle decreases) from touchdown to the sweep limit, "
                    "so choose sweep_limit < touchdown")
        object.__setattr__(self, "legs", legs)
        object.__setattr__(self, "touchdown", td)
        object.__setattr__(self, "torque", T)
        object.__setattr__(self, "sweep_limit", sw)

    name = "the bounding controller"

    # -- the Actuation interface ----------------------------------------------------------
    @property
    def key(self):
        """What the hybrid system depends on: the sweep reference and the legs (not the input
        values, nor the drive: its constants are runtime parameters, :attr:`parameter_names`)."""
        return (type(self).__name__, self.sweep_reference, self.legs)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The drive's constants as the map's runtime parameters: ``drive_<name>`` for each
        :class:`~stridemap.robot.drive.DriveCoefficients` (so one compiled library serves every drive)."""
        return tuple(f"drive_{n}" for n in DriveCoefficients.names())

    @property
    def parameter_values(self) -> tuple[float, ...]:
        """The coefficients of this controller's drive (:meth:`DriveCoefficients.of`)."""
        return DriveCoefficients.of(self.drive).values()

    @property
    def touchdown_inputs(self) -> tuple[int, ...]:
        """The touchdown angles are the first :attr:`nlegs` inputs."""
        return tuple(range(self.nlegs))

    @property
    def flags(self) -> tuple[str, ...]:
        """Per leg: sweeping, voltage-limited, driving (0/1)."""
        return ("sweep", "vlim", "drv")

    @property
    def initial_flags(self) -> dict:
        """At the start apex no leg sweeps; the (idle) drives count as driving."""
        return {"drv": 1}

    @property
    def event_kinds(self) -> tuple[str, ...]:
        """The sweep limit, the drive's regime switch and its power-flow switch, per leg."""
        return ("sweep", "regime", "flow")

    @property
    def flows(self) -> tuple:
        """Battery energy; each leg's time sweeping and voltage-limited."""
        return (Flow("battery_energy", "W_el", "J", False, "energy drawn at the battery terminals, ∫ V_b i_b dt"),
                Flow("sweep_time", "t_sweep", "s", True, "time the leg spends sweeping"),
                Flow("limited_time", "t_vlim", "s", True, "time the leg's drive is voltage-limited"))

    def check_inputs(self, u) -> np.ndarray:
        """The input vector ``u`` validated as a controller (:meth:`with_inputs`), as floats."""
        return np.asarray(self.with_inputs([float(v) for v in np.asarray(u, float).ravel()]).inputs(), float)

    def commands(self, s, sweep):
        """(commanded hip torques, their polarities, the legs whose drive is on) at the actuated
        state ``s`` with the sweep flags ``sweep``.

        Massless legs (``s.flight_torques`` is None): τ_cmd = −T sweep, polarity −sweep, on where
        sweeping. Legs with mass: a leg on the ground as before; a leg in the air servos, τ_cmd =
        τ_fl (the template's flight law, ``s.flight_torques``), always on, its polarity
        σ = 1 − 2 sweep held in the ``sweep`` flag (1: the drive pushes the leg back, σ = −1, as
        while sweeping), set to sign(τ_fl) by :meth:`settle` and flipped by the polarity event where
        σ τ_fl falls through zero (:meth:`indicator`).
        """
        nl = self.nlegs
        air = s.flight_torques
        cmd = [-s.input(nl + i) * sweep[i] for i in range(nl)]
        pol = [-sw for sw in sweep]
        if air is None:
            return cmd, pol, list(sweep)
        ground = [s.modes[i] == 1 for i in range(nl)]
        return ([ca.if_else(ground[i], cmd[i], air[i]) for i in range(nl)],
                [ca.if_else(ground[i], pol[i], 1 - 2 * sweep[i]) for i in range(nl)],
                [ca.if_else(ground[i], sweep[i], 1) for i in range(nl)])

    def _drive(self, s, sweep, vlim=None, drv=None):
        """(the drive in flag form, the commands of :meth:`commands`) at the actuated state ``s``
        with the sweep flags ``sweep`` and the state's ``vlim``/``drv`` flags (or those given)."""
        nl = self.nlegs
        cmds = self.commands(s, sweep)
        vlim = [s.flag("vlim", i) for i in range(nl)] if vlim is None else vlim
        drv = [s.flag("drv", i) for i in range(nl)] if drv is None else drv
        coef = DriveCoefficients.symbolic(lambda n: s.parameter(f"drive_{n}"))
        return drive_flags(coef, cmds[0], s.hip_speed, cmds[1], vlim, drv), cmds

    def _h(self, s, i):
        """The sweep-limit indicator of leg i at ``s``, with the map's sweep-limit input."""
        return self.sweep_indicator(i, s.legs[i][1], s.theta, s.input(2 * self.nlegs + i))

    def field(self, s) -> ActuationField:
        """The hip torques the drive delivers for the commanded −T of the sweeping legs (and, on
        legs with mass, for the servo's command of the legs in the air: ``flight_torques``); the
        rates V_b i_b of the battery energy and the flags of the sweeping and limited times."""
        nl = self.nlegs
        sweep = [s.flag("sweep", i) for i in range(nl)]
        vlim = [s.flag("vlim", i) for i in range(nl)]
        dr, cmds = self._drive(s, sweep)
        h = [self._h(s, i) for i in range(nl)]
        torques = tuple(dr.legs[i].torque for i in range(nl))
        massive = s.flight_torques is not None
        t_sweep = [sweep[i] * (s.modes[i] == 1) for i in range(nl)] if massive else sweep
        return ActuationField(torques=torques,
                              rates={"W_el": dr.battery_power, "t_sweep": t_sweep, "t_vlim": vlim},
                              terms=(sweep, cmds, dr, h),
                              flight_torques=torques if massive else None)

    def indicator(self, kind, leg, s, field):
        """The sweep limit h (armed while sweeping in stance), the regime ±g and the power flow
        (armed while the leg's drive is on: sweeping, or servoing in the air on legs with mass);
        +1 elsewhere and once the stride is done."""
        sweep, (cmd, pol, on_), dr, h = field.terms
        i, one, done = leg, ca.SX(1), s.done
        if kind == "sweep":  # the sweep limit: h = φ − γ_sweep falls through zero
            on = ca.logic_and(ca.logic_and(s.modes[i] == 1, sweep[i] == 1), done == 0)
            return ca.if_else(on, h[i], one)
        if kind == "regime":  # current mode ↔ voltage-limited: ±g falls through zero
            g = dr.legs[i].regime_indicator
            vl = s.flag("vlim", i)
            return ca.if_else(ca.logic_and(on_[i] == 1, done == 0), ca.if_else(vl == 1, -g, g), one)
        # flow: driving ↔ back-driven: ±(power-flow indicator) falls through zero
        g = dr.legs[i].power_flow_indicator
        dv = s.flag("drv", i)
        flow = ca.if_else(dv == 1, g, -g)
        if s.flight_torques is not None:
            # a servoing leg in the air: also its polarity, σ τ_cmd falling through zero
            flow = ca.if_else(s.modes[i] == 1, flow, ca.fmin(pol[i] * cmd[i] + POLARITY_MARGIN, flow))
        return ca.if_else(ca.logic_and(on_[i] == 1, done == 0), flow, one)

    def on_event(self, kind, leg, s) -> dict:
        """Sweep limit: the torque is removed and the drives settle (rule 2); regime and flow: the
        leg's flag toggles. On legs with mass the flow event of a leg in the air is also its
        polarity's: where σ τ_cmd is the indicator that fell through zero (the smaller of the two),
        σ flips and the drives' regimes settle (the command changed sign), else drv toggles."""
        i = leg
        if kind == "sweep":
            up = {("sweep", i): 0}
            return {**up, **self.settle(s.updated(up))}
        name = "vlim" if kind == "regime" else "drv"
        toggle = {(name, i): 1 - s.flag(name, i)}
        if kind != "flow" or s.flight_torques is None:
            return toggle
        nl = self.nlegs
        sweep = [s.flag("sweep", j) for j in range(nl)]
        dr, (cmd, pol, _) = self._drive(s, sweep)
        g = dr.legs[i].power_flow_indicator
        flow = ca.if_else(s.flag("drv", i) == 1, g, -g)
        polarity = ca.logic_and(s.modes[i] != 1, pol[i] * cmd[i] + POLARITY_MARGIN < flow)
        flip = {("sweep", i): 1 - sweep[i]}
        flipped = {**flip, **self.settle_regimes(s.updated(flip))}
        return {k: ca.if_else(polarity, flipped.get(k, s.flag(*k)), toggle.get(k, s.flag(*k)))
                for k in {**flipped, **toggle}}

    def on_touchdown(self, leg, s) -> dict:
        """The leg sweeps if a torque is commanded and it is ahead of its sweep limit (rule 3)."""
        h = self._h(s, leg)
        return {("sweep", leg): ca.if_else(ca.logic_and(s.input(self.nlegs + leg) > 0, h > 0), 1, 0)}

    def on_liftoff(self, leg, s) -> dict:
        """The sweep ends at lift-off (rule 4): on massless legs the amplifier is off; on legs with
        mass the servo takes the leg over (its polarity and regime set by :meth:`settle`, which follows)."""
        return {("sweep", leg): 0, ("vlim", leg): 0, ("drv", leg): 1}

    def settle(self, s) -> dict:
        """Drive flags consistent with the state (rule 2): on legs with mass each leg in the air
        first gets the polarity of its servo's command (σ = sign τ_fl: ``sweep`` = 1 where τ_fl < 0),
        then the regimes (:meth:`settle_regimes`)."""
        pre = {}
        if s.flight_torques is not None:
            for i in range(self.nlegs):
                pre[("sweep", i)] = ca.if_else(s.modes[i] == 1, s.flag("sweep", i),
                                               ca.if_else(s.flight_torques[i] < 0, 1, 0))
            s = s.updated(pre)
        return {**pre, **self.settle_regimes(s)}

    def settle_regimes(self, s) -> dict:
        """The regimes of :meth:`settle`: every leg whose drive is on (sweeping; on legs with mass
        also servoing in the air) is put in the regime its indicator selects. The regime sets are
        tried with fewer voltage-limited legs first (as :func:`~stridemap.robot.drive.regimes_at`);
        the battery equation has one solution, so the first consistent set is the regime."""
        nl = self.nlegs
        sweep = [s.flag("sweep", i) for i in range(nl)]
        on = self.commands(s, sweep)[2]
        ones = [1] * nl
        sets = [c for n in range(nl + 1) for c in itertools.combinations(range(nl), n)]
        choice = [ca.SX(0) for _ in range(nl)]
        for chosen in reversed(sets):
            vl = [on[i] * (1 if i in chosen else 0) for i in range(nl)]
            dr = self._drive(s, sweep, vl, ones)[0]
            ok = 1
            for i in range(nl):
                g = dr.legs[i].regime_indicator
                ok = ca.logic_and(ok, ca.logic_or(on[i] == 0, g <= 0 if i in chosen else g >= 0))
            choice = [ca.if_else(ok, vl[i], choice[i]) for i in range(nl)]
        dr = self._drive(s, sweep, choice, ones)[0]
        out = {}
        for i in range(nl):
            out[("vlim", i)] = choice[i]
            out[("drv", i)] = ca.if_else(dr.legs[i].power_flow_indicator >= 0, 1, 0)
        return out

    # -- the controller -------------------------------------------------------------------
    def drive_flags(self, torques, speeds, polarity, limited, driving):
        """The drive's flag form (:func:`stridemap.robot.drive.drive_flags`) through this controller's drive."""
        return drive_flags(self.drive, torques, speeds, polarity, limited, driving)

    @property
    def nlegs(self) -> int:
        return len(self.legs)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the map inputs: touchdown angles, then torques, then sweep limits."""
        return (tuple(f"{leg}_touchdown_angle" for leg in self.legs) + tuple(f"{leg}_torque" for leg in self.legs)
                + tuple(f"{leg}_sweep_limit" for leg in self.legs))

    def inputs(self) -> tuple[float, ...]:
        """The controller as one input vector, in :attr:`input_names` order."""
        return self.touchdown + self.torque + self.sweep_limit

    def with_inputs(self, u) -> "BoundingController":
        """A copy with the input vector ``u`` (:attr:`input_names` order), validated again."""
        u = tuple(u)
        n = self.nlegs
        if len(u) != 3 * n:
            raise ValueError(f"controller input vector needs {3 * n} values ({', '.join(self.input_names)}), got {len(u)}")
        return BoundingController(touchdown=u[:n], torque=u[n:2 * n], sweep_limit=u[2 * n:], drive=self.drive,
                                  sweep_reference=self.sweep_reference, legs=self.legs)

    def sweep_indicator(self, leg: int, gamma, theta, sweep_limit=None):
        """h of leg ``leg`` (:func:`sweep_indicator`); ``sweep_limit`` may be a symbol (default: own value)."""
        lim = self.sweep_limit[leg] if sweep_limit is None else sweep_limit
        return sweep_indicator(gamma, theta, lim, self.sweep_reference)

    def stance_mode_at_touchdown(self, leg: int, gamma, theta) -> str:
        """``"sweep"`` if the leg touches down ahead of its sweep limit with a torque, else ``"coast"``."""
        if self.torque[leg] == 0:
            return "coast"
        return "sweep" if self.sweep_indicator(leg, float(gamma), float(theta)) > 0 else "coast"

    def polarity(self, leg: int, mode: str) -> int:
        """Sign of the commanded torque of ``leg`` in ``mode`` (the drive's :class:`LegRegime` polarity)."""
        t = commanded_torque(self.torque[leg], mode)
        return (t > 0) - (t < 0)

    def regime(self, leg: int, mode: str, *, limited=False, driving=True) -> LegRegime:
        """The drive regime of ``leg`` in controller ``mode``."""
        s = self.polarity(leg, mode)
        return LegRegime(s, limited and s != 0, driving)
