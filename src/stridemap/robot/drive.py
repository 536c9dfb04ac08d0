"""The Scout II drive (thesis Section 2.6): battery, current amplifiers, DC motors, transmission.

The drive maps the torque the controller commands at a hip and the hip's joint speed
relative to the body (φ̇ = γ̇ − θ̇, the coordinate the generated equations' torque ``tau``
works on, power Π = φ̇ τ) to the torque the hip receives. The model, per motor:

* **Battery**, Eq. (2.49): V_b = V_nom − R_in i_b, one battery for every motor; i_b is the
  sum of the motors' supply currents (plus a constant auxiliary load ``i_aux``).
* **Amplifier**, Fig. 2.12: a current source in series with the motor, connecting the
  battery with the polarity s = sign(commanded torque). In *current mode* the motor current
  is the commanded one, i = i_cmd, whatever the back EMF, as long as the terminal voltage it
  needs, V_m = R_A i + K_ω ω (Eq. 2.50), satisfies s V_m ≤ V_b. Beyond that
  (ω > ω_max, Eqs. 2.54-2.56) the amplifier is an ideal conductor: V_m = s V_b and
  i = (s V_b − K_ω ω) / R_A (*voltage-limited*). |i_cmd| ≤ i_max = 12 A.
* **Supply current** (how the regenerating quadrants are treated): the amplifier is in
  series with the motor, so the battery supplies i_s = s i per motor in both regimes. In
  current mode i_s = |i_cmd| ≥ 0 even in the generating quadrants (2 and 4): the series
  (linear) amplifier dissipates the generated power and the battery's, nothing flows back.
  In the voltage-limited regime the motor sits directly across the battery; beyond the
  no-load speed its current reverses and i_s < 0 charges the battery (regeneration).
  With polarity s = 0 (no torque commanded) the amplifier is off: i = i_s = 0.
* **Transmission**: planetary gear 72.38 and sprockets 48/34 in series,
  N = 72.38 · 48/34 ≈ 102.18, ω = N φ̇; efficiencies η = η_planetary · η_sprocket
  (Table 2.3: "up to" 68 % and 96 %). The efficiency applies in the direction the power
  flows: *driving* (τ_m ω > 0, motor → hip) τ_hip = η N τ_m; *back-driven*
  (hip → motor) τ_hip = N τ_m / η. Each virtual leg is driven by ``motors_per_leg``
  identical motors (two physical legs, Section 2.2), whose hip torques add.
* **Command**: the controller converts the commanded hip torque of a virtual leg to a current
  with the nominal transmission, i_cmd = τ_cmd / (n η N K_T) (n = motors per leg), so the
  hip receives exactly τ_cmd while the drive is current-limited and driving.

Battery sag couples the motors: with C the legs in current mode and S the voltage-limited
ones (n motors each), V_b = V_nom − R_in (i_aux + Σ_C n s i_cmd + Σ_S n (V_b − s K_ω ω)/R_A),
linear in V_b, so

    V_b = (V_nom − R_in (i_aux + Σ_C n s i_cmd) + (R_in K_ω / R_A) Σ_S n s ω)
          / (1 + R_in n_S / R_A),          n_S = number of voltage-limited motors.

Within one regime (which legs are voltage-limited, which are driving, the polarities) every
output is a rational function of the commands and speeds — no ``min``/``max``/``sign`` — so
the functions below accept CasADi SX symbols as well as floats, and a regime switch is an event:

* **regime indicator** (hip-torque units), g = (n η N K_T / R_A)(V_b − s K_ω ω) − s τ_cmd,
  i.e. s (τ_limit − τ_cmd) with τ_limit the voltage-limited torque at the same speed; g > 0 in
  current mode, g < 0 in the voltage-limited regime. At g = 0 the two regimes give the same
  current, battery voltage and torque (continuity). If only one leg switches, g evaluated with
  the voltage-limited V_b is g_current / (1 + n R_in / R_A): same zero, same sign.
* **power-flow indicator**: s φ̇ in current mode (its zero is ω = 0, where the hip torque jumps
  by η² because the efficiency changes side) and s i = i_s in the voltage-limited regime (zero at
  the no-load speed, where the torque is zero on both sides). Positive while driving.

The torque-speed line of Eq. (2.50) has no-load speed V_m/K_ω (Eq. 2.51, printed with "K_m"),
stall torque K_T V_m / R_A (Eq. 2.52) and slope dω/dτ = −R_A/(K_ω K_T) (Eq. 2.53), independent
of V_m. The thesis's Eq. (2.55) divides by K_T; the speed at which V_m reaches V_b is
ω_max = (V_b − R_A i)/K_ω (its K_T is a slip; numerically K_T = K_ω in SI units).

Left out: motor inductance and amplifier voltage drop (as in the thesis), the mechanical
stop, static friction and the freewheeling diodes of a disabled bridge (with s = 0 a shaft
spun beyond the no-load speed would conduct; the hip never gets there in a stride).

Example
-------
>>> from stridemap.robot.drive import DriveParams, drive, regimes_at
>>> p = DriveParams()
>>> round(p.gear_ratio, 2), round(p.efficiency, 4), round(p.max_hip_torque, 2)
(102.18, 0.6528, 62.28)
>>> reg = regimes_at(p, [-20.0, -20.0], [-1.0, -1.0])     # slow sweep: current mode
>>> out = drive(p, [-20.0, -20.0], [-1.0, -1.0], reg)
>>> [r.limited for r in reg], round(out.legs[0].torque, 6)
([False, False], -20.0)
>>> reg = regimes_at(p, [-20.0, -20.0], [-5.0, -5.0])     # fast sweep: voltage-limited
>>> out = drive(p, [-20.0, -20.0], [-5.0, -5.0], reg)
>>> [r.limited for r in reg], round(out.legs[0].torque, 3), round(out.battery_voltage, 3)
([True, True], -13.344, 22.857)
"""
from __future__ import annotations

import itertools
import numbers
from dataclasses import dataclass, fields

import numpy as np

from ..util.validation import check_real

__all__ = [
    "DriveParams", "LegRegime", "LegDrive", "DriveOutput", "command_current", "battery_voltage",
    "leg_drive", "drive", "drive_flags", "DriveCoefficients", "regimes_at", "regime_indicator", "power_flow_indicator",
    "no_load_speed", "stall_torque", "torque_speed_slope",
]


@dataclass(frozen=True)
class DriveParams:
    """Battery, amplifier, motor and transmission constants (SI units), validated.

    From the thesis (Section 2.6, Table 2.3): ``V_nom`` = 24.4 V and ``R_in`` = 0.15 Ω
    (least-squares fit of Eq. 2.49 to a logged run), ``i_max`` = 12 A (amplifier peak),
    ``planetary_ratio`` = 72.38, ``sprocket_ratio`` = 48/34, ``sprocket_efficiency`` = 0.96,
    ``planetary_efficiency`` = 0.68 (Table 2.3's "max. gear efficiency").

    **Not in the thesis** (it names no motor and gives no constants): ``K_T`` = 0.0389 N m/A,
    ``K_omega`` = 0.0389 V s/rad and ``R_A`` = 1.16 Ω are representative of a 24 V, 70 W class
    graphite-brushed DC motor (Maxon RE 36 size); K_ω = K_T is the SI identity of an ideal DC
    motor. With them the no-load hip speed at 24.4 V is 6.1 rad/s and the current mode at
    12 A ends at 2.6 rad/s, the "peak power region" the thesis describes. Replace them with
    the datasheet values of the actual motor. ``motors_per_leg`` = 2 (a virtual leg is two
    physical legs, each with its own hip motor) and ``n_motors`` = 4 (Scout II's four hip
    motors share the battery); ``i_aux`` = 0 A: other loads on the battery (electronics) are
    not modelled separately — the fit of Eq. 2.49 lumps them.

    Attributes
    ----------
    V_nom: ideal battery voltage [V] (> 0)
    R_in: battery internal resistance [Ω] (>= 0)
    i_max: amplifier peak current [A] (> 0)
    K_T: motor torque constant [N m/A] (> 0)
    K_omega: motor speed (back-EMF) constant [V s/rad] (> 0)
    R_A: armature resistance [Ω] (> 0)
    planetary_ratio, sprocket_ratio: reduction ratios [-] (> 0); motor speed = product × hip speed
    planetary_efficiency, sprocket_efficiency: [-] in (0, 1]
    motors_per_leg: motors driving one virtual leg (integer >= 1)
    n_motors: motors on the battery (integer >= motors_per_leg); idle ones draw nothing
    i_aux: constant auxiliary battery load [A] (>= 0)

    Example
    -------
    >>> DriveParams(R_in=-0.1)
    Traceback (most recent call last):
    ...
    ValueError: drive parameter 'R_in' must be >= 0, got -0.1
    """

    V_nom: float = 24.4
    R_in: float = 0.15
    i_max: float = 12.0
    K_T: float = 0.0389
    K_omega: float = 0.0389
    R_A: float = 1.16
    planetary_ratio: float = 72.38
    sprocket_ratio: float = 48.0 / 34.0
    planetary_efficiency: float = 0.68
    sprocket_efficiency: float = 0.96
    motors_per_leg: int = 2
    n_motors: int = 4
    i_aux: float = 0.0

    _positive = ("V_nom", "i_max", "K_T", "K_omega", "R_A", "planetary_ratio", "sprocket_ratio")
    _nonnegative = ("R_in", "i_aux")
    _efficiency = ("planetary_efficiency", "sprocket_efficiency")
    _integer = ("motors_per_leg", "n_motors")

    def __post_init__(self):
        for f in fields(self):
            name, value = f.name, getattr(self, f.name)
            if name in self._integer:
                if isinstance(value, bool) or not isinstance(value, int) and not (
                        isinstance(value, float) and value.is_integer()):
                    raise ValueError(f"drive parameter {name!r} must be a whole number, got {value!r}")
                v = int(value)
                if v < 1:
                    raise ValueError(f"drive parameter {name!r} must be >= 1, got {v}")
            else:
                v = check_real(name, value, positive=name in self._positive,
                               nonnegative=name in self._nonnegative, what="drive parameter")
                if name in self._efficiency and not 0 < v <= 1:
                    raise ValueError(f"drive parameter {name!r} is an efficiency and must be in (0, 1], got {v!r}")
            object.__setattr__(self, name, v)
        if self.n_motors < self.motors_per_leg:
            raise ValueError(f"drive parameter 'n_motors' ({self.n_motors}) must be >= 'motors_per_leg' "
                             f"({self.motors_per_leg}): the battery feeds every motor of a leg")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes) -> "DriveParams":
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - set(self.names())
        if unknown:
            raise ValueError(f"unknown drive parameter(s) {sorted(unknown)}; valid names: {', '.join(self.names())}")
        return type(self)(**{**self.as_dict(), **changes})

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n in self.names()}

    @property
    def gear_ratio(self) -> float:
        """N = planetary × sprocket ratio: motor speed ω = N φ̇."""
        return self.planetary_ratio * self.sprocket_ratio

    @property
    def efficiency(self) -> float:
        """η = η_planetary η_sprocket of the whole transmission."""
        return self.planetary_efficiency * self.sprocket_efficiency

    @property
    def max_hip_torque(self) -> float:
        """Largest commandable hip torque of a virtual leg, n η N K_T i_max [N m]."""
        return self.motors_per_leg * self.efficiency * self.gear_ratio * self.K_T * self.i_max


@dataclass(frozen=True)
class LegRegime:
    """The discrete drive mode of one virtual leg (all its motors alike).

    Attributes
    ----------
    polarity: s = sign of the commanded torque (−1, 0, +1); 0: amplifier off
    limited: True in the voltage-limited regime (V_m = s V_b), False in current mode
    driving: True if power flows from the motor to the hip (efficiency η), False if back-driven (1/η)
    """

    polarity: int
    limited: bool = False
    driving: bool = True

    def __post_init__(self):
        if self.polarity not in (-1, 0, 1):
            raise ValueError(f"LegRegime 'polarity' must be -1, 0 or +1, got {self.polarity!r}")
        if self.polarity == 0 and self.limited:
            raise ValueError("LegRegime with polarity 0 (amplifier off) cannot be voltage-limited")


@dataclass(frozen=True)
class LegDrive:
    """What one virtual leg's drive does (floats or CasADi expressions).

    Attributes
    ----------
    torque: delivered hip torque of the virtual leg [N m] (sign of the generated code's tau)
    current: current of each of its motors [A]
    supply_current: battery current of each motor, s i [A] (< 0: regenerating)
    motor_voltage: motor terminal voltage [V]
    regime_indicator: g [N m], > 0 current mode, < 0 voltage-limited, 0 at the switch
    power_flow_indicator: > 0 driving, < 0 back-driven ([rad/s] in current mode, [A] limited)
    mechanical_power: τ_hip φ̇ [W], the power the hip puts into the leg (Π of Eq. 2.25)
    electrical_power: n V_b i_s [W], the power the leg's motors draw from the battery terminals
    copper_loss: n R_A i² [W]
    """

    torque: object
    current: object
    supply_current: object
    motor_voltage: object
    regime_indicator: object
    power_flow_indicator: object
    mechanical_power: object
    electrical_power: object
    copper_loss: object


@dataclass(frozen=True)
class DriveOutput:
    """Every leg's drive and the shared battery.

    Attributes
    ----------
    legs: one :class:`LegDrive` per virtual leg
    battery_voltage: V_b [V] (Eq. 2.49)
    battery_current: i_b [A]
    battery_power: V_b i_b [W], electrical power at the battery terminals
    source_power: V_nom i_b [W], including the internal loss R_in i_b²
    """

    legs: tuple
    battery_voltage: object
    battery_current: object
    battery_power: object
    source_power: object


def _is_number(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _sign(x) -> int:
    return int(x > 0) - int(x < 0)


def no_load_speed(p: DriveParams, V_m):
    """ω_noload = V_m / K_ω [rad/s], Eq. (2.51), at motor terminal voltage V_m [V]."""
    return V_m / p.K_omega


def stall_torque(p: DriveParams, V_m):
    """τ_stall = K_T V_m / R_A [N m] at the motor shaft, Eq. (2.52)."""
    return p.K_T * V_m / p.R_A


def torque_speed_slope(p: DriveParams) -> float:
    """dω/dτ = −R_A / (K_ω K_T) [rad/(s N m)] of Eq. (2.50), Eq. (2.53): independent of V_m."""
    return -p.R_A / (p.K_omega * p.K_T)


def command_current(p: DriveParams, torque_cmd):
    """i_cmd = τ_cmd / (n η N K_T) [A per motor] for a commanded virtual-leg hip torque [N m].

    A float beyond the amplifier's peak current raises a ``ValueError`` naming the limit.
    """
    i = torque_cmd / (p.motors_per_leg * p.efficiency * p.gear_ratio * p.K_T)
    if _is_number(torque_cmd) and abs(i) > p.i_max * (1 + 1e-12):
        raise ValueError(
            f"commanded hip torque {torque_cmd!r} N m needs {abs(i):.4g} A per motor, above the amplifier "
            f"peak i_max = {p.i_max:g} A; the drive reaches at most |torque| = {p.max_hip_torque:.4g} N m")
    return i


def _check(p: DriveParams, torques, speeds, regimes):
    if not (len(torques) == len(speeds) == len(regimes)):
        raise ValueError(f"need one commanded torque, hip speed and regime per leg; got "
                         f"{len(torques)}, {len(speeds)}, {len(regimes)}")
    if len(torques) * p.motors_per_leg > p.n_motors:
        raise ValueError(f"{len(torques)} legs × {p.motors_per_leg} motors per leg exceed the "
                         f"{p.n_motors} motors on the battery (drive parameter 'n_motors')")
    for k, (t, r) in enumerate(zip(torques, regimes)):
        if not isinstance(r, LegRegime):
            raise ValueError(f"regime of leg {k} must be a LegRegime, got {type(r).__name__}")
        if _is_number(t) and r.polarity != _sign(t):
            raise ValueError(f"leg {k}: regime polarity {r.polarity} does not match the commanded torque {t!r}")


def battery_voltage(p: DriveParams, torques, speeds, regimes):
    """V_b of the regime set (closed form above; Eqs. 2.49, 2.56) [V].

    ``torques``: commanded hip torque per virtual leg [N m]; ``speeds``: hip joint speed
    φ̇ per leg [rad/s]; ``regimes``: one :class:`LegRegime` per leg.
    """
    _check(p, torques, speeds, regimes)
    n, N = p.motors_per_leg, p.gear_ratio
    num = p.V_nom - p.R_in * p.i_aux
    n_lim = 0
    for t, w, r in zip(torques, speeds, regimes):
        if r.polarity == 0:
            continue
        if r.limited:
            num = num + p.R_in * p.K_omega / p.R_A * n * r.polarity * (N * w)
            n_lim += n
        else:
            num = num - p.R_in * n * r.polarity * command_current(p, t)
    return num / (1 + p.R_in * n_lim / p.R_A)


def regime_indicator(p: DriveParams, torque_cmd, speed, regime: LegRegime, V_b):
    """g = (n η N K_T / R_A)(V_b − s K_ω N φ̇) − s τ_cmd [N m]; > 0 in current mode.

    Its zero is the current ↔ voltage-limited switch (Eqs. 2.54-2.55: s V_m = V_b). With
    polarity 0 (amplifier off) there is no switch and g = 1.
    """
    s = regime.polarity
    if s == 0:
        return 1.0
    n, N = p.motors_per_leg, p.gear_ratio
    return n * p.efficiency * N * p.K_T / p.R_A * (V_b - s * p.K_omega * N * speed) - s * torque_cmd


def power_flow_indicator(p: DriveParams, torque_cmd, speed, regime: LegRegime, V_b):
    """> 0 while the motor drives the hip: s φ̇ in current mode, s i in the voltage-limited one.

    With polarity 0 there is no torque and the indicator is 1.
    """
    s = regime.polarity
    if s == 0:
        return 1.0
    if regime.limited:
        return (V_b - s * p.K_omega * p.gear_ratio * speed) / p.R_A
    return s * speed


def leg_drive(p: DriveParams, torque_cmd, speed, regime: LegRegime, V_b) -> LegDrive:
    """One virtual leg's drive at battery voltage ``V_b`` (see the module docstring)."""
    s = regime.polarity
    n, N = p.motors_per_leg, p.gear_ratio
    w = N * speed
    if s == 0:
        i = 0.0 * speed
        v_m = p.K_omega * w
    elif regime.limited:
        v_m = s * V_b
        i = (v_m - p.K_omega * w) / p.R_A
    else:
        i = command_current(p, torque_cmd)
        v_m = p.R_A * i + p.K_omega * w
    i_s = s * i
    eta = p.efficiency if regime.driving else 1 / p.efficiency
    torque = n * N * p.K_T * i * eta
    return LegDrive(
        torque=torque, current=i, supply_current=i_s, motor_voltage=v_m,
        regime_indicator=regime_indicator(p, torque_cmd, speed, regime, V_b),
        power_flow_indicator=power_flow_indicator(p, torque_cmd, speed, regime, V_b),
        mechanical_power=torque * speed, electrical_power=n * V_b * i_s, copper_loss=n * p.R_A * i * i)


def drive(p: DriveParams, torques, speeds, regimes) -> DriveOutput:
    """Every leg's delivered torque, currents, powers and the battery, in one regime set.

    ``torques``: commanded hip torque per virtual leg [N m] (floats or SX); ``speeds``: hip
    joint speed φ̇ = γ̇ − θ̇ per leg [rad/s]; ``regimes``: one :class:`LegRegime` per leg
    (from :func:`regimes_at` for numbers, or the hybrid system's mode).
    """
    V_b = battery_voltage(p, torques, speeds, regimes)
    legs = tuple(leg_drive(p, t, w, r, V_b) for t, w, r in zip(torques, speeds, regimes))
    i_b = p.i_aux
    for leg in legs:
        i_b = i_b + p.motors_per_leg * leg.supply_current
    return DriveOutput(legs=legs, battery_voltage=V_b, battery_current=i_b,
                       battery_power=V_b * i_b, source_power=p.V_nom * i_b)



@dataclass(frozen=True)
class DriveCoefficients:
    """The constants of the drive's flag form (:func:`drive_flags`): floats, or CasADi symbols where
    the drive is a runtime parameter of a map (one compiled library serves every drive).

    Each is the product or quotient of :class:`DriveParams` fields that :func:`drive_flags` uses as
    one number (:meth:`of` computes it, in that order of operations), so a map with the
    coefficients as parameters evaluates the same floating-point operations as one with the
    numbers folded in:

    * ``n`` = motors per leg, ``N`` = gear ratio, ``eta`` = η; ``V_nom``, ``R_in``, ``R_A``,
      ``K_omega``, ``i_aux`` as in :class:`DriveParams`;
    * ``k_cmd`` = n η N K_T (commanded hip torque per motor current, the divisor of i_cmd);
    * ``v_free`` = V_nom − R_in i_aux (the battery voltage without the motors' current);
    * ``k_emf`` = R_in K_ω / R_A (the battery sag per unit back EMF of a voltage-limited motor);
    * ``k_torque`` = n N K_T (hip torque per motor current before the efficiency);
    * ``k_regime`` = n η N K_T / R_A (the regime indicator's scale);
    * ``k_copper`` = n R_A (copper loss per squared current);
    * ``k_sag`` = R_in n (the battery sag per motor current of a leg), ``k_emf_n`` = k_emf n, and
      ``k_bemf`` = K_ω N (back EMF per hip speed): products that CasADi folds into one constant
      where the drive's numbers are compiled in (c₁ (c₂ x) → (c₁ c₂) x), so that the map with the
      coefficients as parameters computes what the map with the numbers did, to the last bit.

    Example
    -------
    >>> c = DriveCoefficients.of(DriveParams())
    >>> round(c.k_cmd, 4), c.v_free, DriveCoefficients.names()[:3]
    (5.1897, 24.4, ('n', 'N', 'eta'))
    """

    n: object
    N: object
    eta: object
    V_nom: object
    R_in: object
    R_A: object
    K_omega: object
    i_aux: object
    k_cmd: object
    v_free: object
    k_emf: object
    k_torque: object
    k_regime: object
    k_copper: object
    k_sag: object
    k_emf_n: object
    k_bemf: object

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The coefficients' names, in :meth:`values` order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def of(cls, p: DriveParams) -> "DriveCoefficients":
        """The coefficients of the drive ``p`` (floats; any object with its fields and derived
        quantities: symbols for :meth:`jacobian`)."""
        n, N, eta = p.motors_per_leg, p.gear_ratio, p.efficiency
        return cls(n=n, N=N, eta=eta, V_nom=p.V_nom, R_in=p.R_in, R_A=p.R_A, K_omega=p.K_omega, i_aux=p.i_aux,
                   k_cmd=p.motors_per_leg * p.efficiency * p.gear_ratio * p.K_T,
                   v_free=p.V_nom - p.R_in * p.i_aux, k_emf=p.R_in * p.K_omega / p.R_A,
                   k_torque=n * N * p.K_T, k_regime=n * eta * N * p.K_T / p.R_A, k_copper=n * p.R_A,
                   k_sag=p.R_in * n, k_emf_n=p.R_in * p.K_omega / p.R_A * n, k_bemf=p.K_omega * N)

    @classmethod
    def jacobian(cls, p: DriveParams) -> np.ndarray:
        """∂(coefficients)/∂(drive fields) at ``p``: one row per coefficient (:meth:`names`), one
        column per :class:`DriveParams` field (:meth:`DriveParams.names`; the integer fields are
        differentiated as reals). Exact (CasADi's derivative of :meth:`of`)."""
        import casadi as ca
        names = DriveParams.names()
        sym = ca.SX.sym("d", len(names))
        ns = _FieldView(dict(zip(names, [sym[k] for k in range(len(names))])))
        c = cls.of(ns)
        J = ca.Function("dcoef", [sym], [ca.jacobian(ca.vertcat(*[getattr(c, n) for n in cls.names()]), sym)])
        return np.asarray(J([float(getattr(p, n)) for n in names]))

    @classmethod
    def symbolic(cls, value) -> "DriveCoefficients":
        """The coefficients as the symbols ``value(name)`` (e.g. a map's parameters)."""
        return cls(**{n: value(n) for n in cls.names()})

    def values(self) -> tuple:
        """The coefficients in :meth:`names` order (floats for :meth:`of`)."""
        return tuple(float(getattr(self, n)) for n in self.names())


class _FieldView:
    """The fields of a drive as symbols, with the derived quantities of :class:`DriveParams`."""

    def __init__(self, values: dict):
        self.__dict__.update(values)

    gear_ratio = DriveParams.gear_ratio
    efficiency = DriveParams.efficiency


def drive_flags(p, torques, speeds, polarity, limited, driving) -> DriveOutput:
    """:func:`drive` with the regime given as 0/1 *flags* that may be CasADi symbols.

    In a hybrid ODE the regime is a discrete state (changed only by transitions), so the drive
    is written linear in the flags, ``limited`` ℓ and ``driving`` d, with polarity s:

        i   = (1 − ℓ) i_cmd + ℓ (s V_b − K_ω ω) / R_A,   η_eff = d η + (1 − d) / η,
        V_b = (V_nom − R_in (i_aux + Σ (1 − ℓ) n s i_cmd) + (R_in K_ω / R_A) Σ ℓ n s ω)
              / (1 + R_in Σ ℓ n / R_A),

    which equals :func:`drive` at every numeric regime (tested) and is smooth in the continuous
    arguments for fixed flags. Indicators: g as in :func:`regime_indicator` (for s = 0 it is
    (n η N K_T / R_A) V_b > 0), flow = (1 − ℓ) s φ̇ + ℓ s i (0 for s = 0: the caller masks it).
    ``p``: a :class:`DriveParams`, or its :class:`DriveCoefficients` (floats or symbols: the drive
    as parameters of a map).
    """
    if isinstance(p, DriveParams):
        if len(torques) * p.motors_per_leg > p.n_motors:
            raise ValueError(f"{len(torques)} legs × {p.motors_per_leg} motors per leg exceed the {p.n_motors} motors "
                             "on the battery (drive parameter 'n_motors')")
        for t in torques:   # (a commanded torque beyond the amplifiers' reach is refused)
            command_current(p, t)
        p = DriveCoefficients.of(p)
    n, N, eta = p.n, p.N, p.eta
    if not (len(torques) == len(speeds) == len(polarity) == len(limited) == len(driving)):
        raise ValueError("drive_flags needs one torque, speed, polarity, limited and driving flag per leg")
    cmds = [t / p.k_cmd for t in torques]
    num = p.v_free
    den = 1
    for i_c, w, s, lim in zip(cmds, speeds, polarity, limited):
        num = num - p.k_sag * (1 - lim) * s * i_c + p.k_emf_n * lim * s * (N * w)
        den = den + p.k_sag * lim / p.R_A
    V_b = num / den
    legs = []
    i_b = p.i_aux
    for t, i_c, w, s, lim, d in zip(torques, cmds, speeds, polarity, limited, driving):
        omega = N * w
        i = (1 - lim) * i_c + lim * (s * V_b - p.k_bemf * w) / p.R_A
        v_m = (1 - lim) * (p.R_A * i_c + p.k_bemf * w) + lim * s * V_b
        i_s = s * i
        torque = p.k_torque * i * (d * eta + (1 - d) / eta)
        g = p.k_regime * (V_b - s * p.K_omega * omega) - s * t
        flow = (1 - lim) * s * w + lim * i_s
        legs.append(LegDrive(torque=torque, current=i, supply_current=i_s, motor_voltage=v_m,
                             regime_indicator=g, power_flow_indicator=flow, mechanical_power=torque * w,
                             electrical_power=n * V_b * i_s, copper_loss=p.k_copper * i * i))
        i_b = i_b + n * i_s
    return DriveOutput(legs=tuple(legs), battery_voltage=V_b, battery_current=i_b,
                       battery_power=V_b * i_b, source_power=p.V_nom * i_b)


def regimes_at(p: DriveParams, torques, speeds) -> tuple[LegRegime, ...]:
    """The consistent regime of every leg at numeric commands and speeds.

    Each motor's supply current, min(|i_cmd|, (V_b − s K_ω ω)/R_A), does not decrease with
    V_b, so V_b = V_nom − R_in i_b(V_b) has exactly one solution and the regimes are unique.
    The regime sets are tried in order of the number of voltage-limited legs; the first one
    whose indicators agree (g >= 0 in current mode, g <= 0 limited) is returned, so exactly at
    g = 0 a leg is reported in current mode (both regimes give the same numbers there).
    A leg driven backwards so fast that even −V_b cannot hold the commanded current
    (s V_m < −V_b) is outside the model and raises a ``ValueError``.
    """
    torques = [check_real(f"torques[{k}]", t, what="") for k, t in enumerate(torques)]
    speeds = [check_real(f"speeds[{k}]", w, what="") for k, w in enumerate(speeds)]
    if len(torques) != len(speeds):
        raise ValueError(f"need one hip speed per commanded torque; got {len(speeds)} and {len(torques)}")
    for t in torques:
        command_current(p, t)
    pol = [_sign(t) for t in torques]
    active = [k for k, s in enumerate(pol) if s != 0]
    for n_lim in range(len(active) + 1):
        for chosen in itertools.combinations(active, n_lim):
            regs = [LegRegime(s, k in chosen) for k, s in enumerate(pol)]
            V_b = battery_voltage(p, torques, speeds, regs)
            g = [regime_indicator(p, t, w, r, V_b) for t, w, r in zip(torques, speeds, regs)]
            if all((gk <= 0) if r.limited else (gk >= 0) for r, gk in zip(regs, g)):
                break
        else:
            continue
        break
    else:  # pragma: no cover - unique solution of a monotone equation (see above)
        raise RuntimeError("no consistent drive regime")
    out = []
    for k, (t, w, r) in enumerate(zip(torques, speeds, regs)):
        if r.polarity and not r.limited:
            v_m = p.R_A * command_current(p, t) + p.K_omega * p.gear_ratio * w
            if r.polarity * v_m < -V_b:
                raise ValueError(
                    f"leg {k}: hip speed {w!r} rad/s against the commanded torque {t!r} N m needs a motor "
                    f"voltage {v_m:.4g} V beyond the battery's -{V_b:.4g} V; outside the drive model")
        flow = power_flow_indicator(p, t, w, r, V_b)
        out.append(LegRegime(r.polarity, r.limited, driving=bool(flow >= 0)))
    return tuple(out)
