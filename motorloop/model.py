"""The plant types: the motor's physical constants and the first-order model.

Both are frozen and validated on construction; numbers come from the derivation's
expressions as :mod:`motorloop.derivation.codegen` prints them (``motorloop/_formulas.py``,
kept fresh by a test), never from formulas typed in here. The core imports nothing from
the domain folders.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar

from motorloop import _formulas as formulas
from motorloop import validate as v
from motorloop.display import RichDisplay
from motorloop.errors import ParameterError

if TYPE_CHECKING:
    import control

__all__ = [
    "MotorParameters",
    "FirstOrderPlant",
    "SecondOrderPlant",
    "UnderdampedPlant",
    "lab_pole_rad_s",
    "natural_form",
]


@dataclass(frozen=True, slots=True)
class MotorParameters(RichDisplay):
    """The armature circuit and load gear of a DC motor, in SI units (guide section 2).

    Examples
    --------
    >>> motor = MotorParameters(1.0, 0.5, 0.01, 0.01, 0.01, 0.1)
    >>> plant = motor.first_order()
    >>> round(plant.k0, 6), round(plant.a, 4)
    (0.0999, 10.01)
    """

    resistance_ohm: float
    """R, armature resistance (> 0)."""
    inductance_h: float
    """L, armature inductance (>= 0; 0 makes the first-order model exact)."""
    ke_v_s_rad: float
    """Ke, back-emf constant in V/(rad/s) (> 0)."""
    kn_nm_a: float
    """Kn, torque constant in N m/A (> 0)."""
    inertia_kg_m2: float
    """J, inertia of motor and load gear in kg m^2 (> 0)."""
    friction_nm_s_rad: float
    """b, viscous friction in N m/(rad/s) (>= 0)."""

    #: The guide's symbols for each field, as used by the CLI and parameter files.
    SYMBOLS: ClassVar[dict[str, str]] = {
        "R": "resistance_ohm",
        "L": "inductance_h",
        "Ke": "ke_v_s_rad",
        "Kn": "kn_nm_a",
        "J": "inertia_kg_m2",
        "b": "friction_nm_s_rad",
    }

    #: The valid range of each field (the CLI flags parse through these too).
    BOUNDS: ClassVar[dict[str, v.Bound]] = {
        "resistance_ohm": replace(v.SI_POSITIVE, unit="ohm"),
        "inductance_h": replace(v.SI_NONNEGATIVE, unit="H"),
        "ke_v_s_rad": replace(v.SI_POSITIVE, unit="V s/rad"),
        "kn_nm_a": replace(v.SI_POSITIVE, unit="N m/A"),
        "inertia_kg_m2": replace(v.SI_POSITIVE, unit="kg m^2"),
        "friction_nm_s_rad": replace(v.SI_NONNEGATIVE, unit="N m s/rad"),
    }

    def __post_init__(self) -> None:
        # named as a parameters file or flag writes it (R), and as the field (resistance_ohm)
        symbols = {field: key for key, field in self.SYMBOLS.items()}
        for name, bound in self.BOUNDS.items():
            value = bound.check("", f"motor parameter {symbols[name]}: {name}", getattr(self, name))
            object.__setattr__(self, name, value)

    @classmethod
    def from_symbols(cls, **values: float) -> MotorParameters:
        """Build from the guide's symbols: ``R``, ``L``, ``Ke``, ``Kn``, ``J``, ``b``."""
        missing = sorted(set(cls.SYMBOLS) - set(values))
        unknown = sorted(set(values) - set(cls.SYMBOLS))
        if missing or unknown:
            raise ParameterError(
                f"motor parameters need exactly R, L, Ke, Kn, J, b; "
                f"missing {missing or 'none'}, unknown {unknown or 'none'}"
            )
        return cls(**{cls.SYMBOLS[key]: value for key, value in values.items()})

    def symbol_values(self) -> dict[str, float]:
        """Return ``{"R": ..., "L": ..., ...}`` in the guide's notation."""
        return {key: getattr(self, field) for key, field in self.SYMBOLS.items()}

    def first_order(self) -> FirstOrderPlant:
        """Return G(s) = k0 a/(s + a), the reduction with L neglected (question 2.1)."""
        args = self._args()
        return FirstOrderPlant(
            k0=float(formulas.motor_k0(*args, m=math)), a=float(formulas.motor_a(*args, m=math))
        )

    def full_coefficients(self) -> tuple[tuple[float], tuple[float, float, float]]:
        """Return (num, den) of Omega/V with the inductance kept, highest power first."""
        args = self._args()
        num = (float(formulas.motor_full_num(*args, m=math)),)
        den = tuple(
            float(getattr(formulas, f"motor_full_den{k}")(*args, m=math)) for k in (2, 1, 0)
        )
        return num, den  # type: ignore[return-value]

    def full_poles_rad_s(self) -> tuple[complex, ...]:
        """Return the full model's poles in rad/s, slowest first.

        The one home of the full motor's poles. They are the roots of the derivation's
        denominator J L s^2 + (J R + L b) s + (Ke Kn + R b) (:meth:`full_coefficients`,
        through the compiled bridge), so G(s) = k0 p1 p2/((s - p1)(s - p2)) as the
        derivation writes it: a stable motor's poles are *negative* (or have negative real
        parts), p1 the dominant (mechanical) one, p2 the fast (electrical) one, about
        -R/L for small L. The small root is taken without cancellation,
        p1 = -2 c0/(c1 + sqrt(c1^2 - 4 c2 c0)), and p2 = c0/(c2 p1); a complex pair is
        listed with its negative imaginary part first. ``L = 0``, or an electrical pole
        so fast that p1 p2 overflows a float, leaves the single pole -a.

        Examples
        --------
        >>> poles = MotorParameters(1.0, 0.01, 1.0, 1.0, 1.0, 1.0).full_poles_rad_s()
        >>> [round(p.real, 4) for p in poles]
        [-2.0206, -98.9794]
        """
        import cmath

        _, (c2, c1, c0) = self.full_coefficients()
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc < 0.0 and c2 > 0.0:  # a complex pair: exact conjugates, real part -c1/(2 c2)
            half = complex(-c1 / (2.0 * c2), math.sqrt(-disc) / (2.0 * c2))
            if cmath.isfinite(half):
                return half.conjugate(), half
        slow = -2.0 * c0 / (c1 + cmath.sqrt(disc))
        fast = c0 / (c2 * slow) if c2 > 0.0 else complex(math.inf)
        if not cmath.isfinite(fast * slow):  # p1 p2 (the step response's gain) overflows
            return (complex(-c0 / c1),)
        pair = (complex(slow), complex(fast))
        return tuple(sorted(pair, key=lambda r: (abs(r.real), r.imag)))

    def delayed(self, delay_s: float) -> SecondOrderPlant | UnderdampedPlant:
        """Return the full model as a plant kind that carries a dead time of ``delay_s``.

        Real poles give a :class:`SecondOrderPlant` (p1, p2), a complex pair an
        :class:`UnderdampedPlant` (wn, zeta): the same G(s), now with e^(-s delay_s).

        Examples
        --------
        >>> p = MotorParameters(2.0, 0.05, 0.05, 0.05, 1e-4, 1e-5).delayed(0.0015)
        >>> type(p).__name__, round(p.wn_rad_s, 3), round(p.zeta, 4), p.delay_s
        ('UnderdampedPlant', 22.45, 0.8931, 0.0015)

        Raises
        ------
        ParameterError
            If the motor has L = 0 (its model is first order: use :meth:`first_order`).
        """
        (num,), (c2, c1, c0) = self.full_coefficients()
        poles = self.full_poles_rad_s()
        if c2 <= 0.0 or len(poles) != 2:
            raise ParameterError(
                "the motor has L = 0 (or a negligible one): its model is first order; "
                "use first_order() with the dead time"
            )
        if poles[0].imag != 0.0:
            return UnderdampedPlant(num / c0, *natural_form(self), delay_s)
        return SecondOrderPlant(num / c0, -poles[0].real, -poles[1].real, delay_s)

    def to_control(self) -> control.TransferFunction:
        """Return the full second-order model as a python-control ``TransferFunction``."""
        import control

        num, den = self.full_coefficients()
        return control.tf(list(num), list(den))

    def _args(self) -> tuple[float, ...]:
        return tuple(self.symbol_values().values())


@dataclass(frozen=True, slots=True)
class FirstOrderPlant(RichDisplay):
    """G(s) = k0 a/(s + a) e^(-s delay_s), the lab's identified model.

    Examples
    --------
    >>> FirstOrderPlant(k0=2.5, a=5.0).time_constant_s
    0.2
    """

    k0: float
    """Static gain in (rad/s)/V (> 0)."""
    a: float
    """Pole (cut-off frequency) in rad/s (> 0)."""
    delay_s: float = 0.0
    """Dead time in s (>= 0)."""

    #: The valid range of each field given by a user: CLI flags and files.
    BOUNDS: ClassVar[dict[str, v.Bound]] = {
        "k0": replace(v.SI_POSITIVE, unit="(rad/s)/V"),
        "a": replace(v.SI_POSITIVE, low=1e-9, high=1e9, unit="rad/s"),
        "delay_s": v.DELAY_S,
    }

    def __post_init__(self) -> None:
        # Fits and optimisers build plants too, so the constructor asks only for sane
        # numbers; BOUNDS (the stated range) applies to what users give: flags and files.
        owner = ""  # messages name the key a model file or flag writes: k0, a, delay_s
        object.__setattr__(self, "k0", v.positive(owner, "k0", self.k0, "(rad/s)/V"))
        object.__setattr__(self, "a", v.positive(owner, "a", self.a, "rad/s"))
        object.__setattr__(self, "delay_s", v.nonnegative(owner, "delay_s", self.delay_s, "s"))

    @property
    def time_constant_s(self) -> float:
        """1/a in s: the time at which the step response reaches 63.2 %."""
        return 1.0 / self.a

    def coefficients(self) -> tuple[tuple[float], tuple[float, float]]:
        """Return (num, den) of the delay-free part, highest power first."""
        return (self.k0 * self.a,), (1.0, self.a)

    def to_control(self, *, pade_order: int | None = None) -> control.TransferFunction:
        """Return a python-control ``TransferFunction``.

        A rational transfer function cannot hold a dead time exactly: with
        ``delay_s > 0`` pass ``pade_order`` to append a Padé approximation.

        Raises
        ------
        ParameterError
            If the plant has a dead time and no ``pade_order`` is given.
        """
        import control

        num, den = self.coefficients()
        rational = control.tf(list(num), list(den))
        if self.delay_s == 0.0:
            return rational
        if pade_order is None:
            raise ParameterError(
                f"plant has a {self.delay_s:g} s dead time, which a TransferFunction cannot "
                "hold exactly; pass pade_order=N for a Padé approximation"
            )
        return rational * control.tf(*control.pade(self.delay_s, pade_order))

    @classmethod
    def from_control(cls, system: Any, *, delay_s: float = 0.0) -> FirstOrderPlant:
        """Return the plant of a python-control first-order lag b/(c s + d).

        A ``TransferFunction`` holds no dead time: give it as ``delay_s``.

        Examples
        --------
        >>> import control
        >>> FirstOrderPlant.from_control(control.tf([12.5], [1, 5]))
        FirstOrderPlant(k0=2.5, a=5.0, delay_s=0.0)

        Raises
        ------
        ParameterError
            If the system is not a first-order lag with a positive gain and pole.
        """
        from motorloop.tfconvert import siso_coefficients

        num, den = siso_coefficients(system, what="a FirstOrderPlant k0 a/(s + a)")
        if num.size != 1 or den.size != 2:
            raise ParameterError(
                "a FirstOrderPlant is k0 a/(s + a): a constant over a first-order "
                f"denominator; got numerator degree {num.size - 1}, denominator degree "
                f"{den.size - 1}"
            )
        a = den[1] / den[0]
        return cls(k0=float(num[0] / den[0] / a), a=float(a), delay_s=delay_s)

    def to_dict(self) -> dict[str, Any]:
        """Return the plant as plain JSON/TOML data."""
        return {"k0": self.k0, "a": self.a, "delay_s": self.delay_s}


@dataclass(frozen=True, slots=True)
class SecondOrderPlant(RichDisplay):
    """G(s) = k0 p1 p2/((s + p1)(s + p2)) e^(-s delay_s): two real poles, p1 <= p2.

    The identified form of the full motor model (guide question 2.1): p1 the mechanical
    pole, p2 the electrical one. It offers what the second-order synthesis reads from a
    :class:`MotorParameters` (:meth:`full_coefficients`, :meth:`first_order`), so a
    measured second-order model is designed like a motor with its inductance.

    Examples
    --------
    >>> SecondOrderPlant(k0=18.5, p1=40.0, p2=160.0).full_coefficients()
    ((118400.0,), (1.0, 200.0, 6400.0))
    """

    k0: float
    """Static gain in (rad/s)/V (> 0)."""
    p1: float
    """Slow (mechanical) pole in rad/s (> 0)."""
    p2: float
    """Fast (electrical) pole in rad/s (>= p1)."""
    delay_s: float = 0.0
    """Dead time in s (>= 0)."""

    #: The valid range of each field given by a user: those of the first-order plant.
    BOUNDS: ClassVar[dict[str, v.Bound]] = {
        "k0": FirstOrderPlant.BOUNDS["k0"],
        "p1": FirstOrderPlant.BOUNDS["a"],
        "p2": FirstOrderPlant.BOUNDS["a"],
        "delay_s": FirstOrderPlant.BOUNDS["delay_s"],
    }

    def __post_init__(self) -> None:
        owner = ""  # messages name the key a model file writes: k0, p1, p2, delay_s
        for name, unit in (("k0", "(rad/s)/V"), ("p1", "rad/s"), ("p2", "rad/s")):
            object.__setattr__(self, name, v.positive(owner, name, getattr(self, name), unit))
        object.__setattr__(self, "delay_s", v.nonnegative(owner, "delay_s", self.delay_s, "s"))
        if self.p2 < self.p1:
            raise ParameterError(
                f"p1 = {self.p1:g} is the slow pole and must not exceed "
                f"p2 = {self.p2:g} rad/s; swap them"
            )

    def full_coefficients(self) -> tuple[tuple[float], tuple[float, float, float]]:
        """Return (num, den) of the delay-free part, highest power first."""
        p1, p2 = self.p1, self.p2
        return (self.k0 * p1 * p2,), (1.0, p1 + p2, p1 * p2)

    def full_poles_rad_s(self) -> tuple[complex, ...]:
        """Return the poles in the convention of :meth:`MotorParameters.full_poles_rad_s`.

        The fields hold the poles' speeds (positive); the poles are their negatives,
        slowest first, as the derivation writes them.

        Examples
        --------
        >>> SecondOrderPlant(k0=18.5, p1=40.0, p2=160.0).full_poles_rad_s()
        ((-40+0j), (-160+0j))
        """
        return complex(-self.p1), complex(-self.p2)

    def first_order(self) -> FirstOrderPlant:
        """Return k0 a/(s + a) with the s^2 term dropped, a = p1 p2/(p1 + p2).

        The same reduction as :meth:`MotorParameters.first_order` (L neglected): it is
        the lab's first-order pole that the HF spec is placed against.
        """
        a = self.p1 * self.p2 / (self.p1 + self.p2)
        return FirstOrderPlant(self.k0, a, self.delay_s)

    def to_dict(self) -> dict[str, Any]:
        """Return the plant as plain JSON/TOML data."""
        return {"k0": self.k0, "p1": self.p1, "p2": self.p2, "delay_s": self.delay_s}


@dataclass(frozen=True, slots=True)
class UnderdampedPlant(RichDisplay):
    """G(s) = k0 wn^2/(s^2 + 2 zeta wn s + wn^2) e^(-s delay_s): a complex pole pair.

    The (wn, zeta) form of the second-order model, beside the real-pole
    :class:`SecondOrderPlant`: a motor whose L/R is comparable to J/b has complex
    poles -zeta wn +- j wn sqrt(1 - zeta^2) (:meth:`MotorParameters.delayed`). The
    guide's "a" of such a plant is its first-order reduction's pole wn/(2 zeta) (the
    s^2 term dropped, as for the real pair): where the HF barrier is placed.

    Examples
    --------
    >>> UnderdampedPlant(k0=20.0, wn_rad_s=30.0, zeta=0.5).full_coefficients()
    ((18000.0,), (1.0, 30.0, 900.0))
    """

    k0: float
    """Static gain in (rad/s)/V (> 0)."""
    wn_rad_s: float
    """Natural frequency wn in rad/s (> 0): the poles' distance from the origin."""
    zeta: float
    """Damping ratio, in (0, 1): the poles are complex."""
    delay_s: float = 0.0
    """Dead time in s (>= 0)."""

    #: The valid range of each field given by a user.
    BOUNDS: ClassVar[dict[str, v.Bound]] = {
        "k0": FirstOrderPlant.BOUNDS["k0"],
        "wn_rad_s": FirstOrderPlant.BOUNDS["a"],
        "zeta": v.Bound(low=0.0, high=1.0, low_open=True, high_open=True, unit=""),
        "delay_s": FirstOrderPlant.BOUNDS["delay_s"],
    }

    def __post_init__(self) -> None:
        owner = ""  # messages name the key a model file writes: k0, wn_rad_s, zeta, delay_s
        for name, unit in (("k0", "(rad/s)/V"), ("wn_rad_s", "rad/s"), ("zeta", "")):
            object.__setattr__(self, name, v.positive(owner, name, getattr(self, name), unit))
        object.__setattr__(self, "delay_s", v.nonnegative(owner, "delay_s", self.delay_s, "s"))
        if not self.zeta < 1.0:
            root = self.wn_rad_s * math.sqrt(self.zeta**2 - 1.0)
            p1, p2 = self.zeta * self.wn_rad_s - root, self.zeta * self.wn_rad_s + root
            raise ParameterError(
                f"zeta = {self.zeta:g} >= 1 gives real poles: use SecondOrderPlant with "
                f"p1 = {p1:g}, p2 = {p2:g} rad/s"
            )

    def full_coefficients(self) -> tuple[tuple[float], tuple[float, float, float]]:
        """Return (num, den) of the delay-free part, highest power first."""
        wn = self.wn_rad_s
        return (self.k0 * wn * wn,), (1.0, 2.0 * self.zeta * wn, wn * wn)

    def full_poles_rad_s(self) -> tuple[complex, ...]:
        """Return the complex pair, negative imaginary part first (as the motor's).

        Examples
        --------
        >>> UnderdampedPlant(k0=1.0, wn_rad_s=2.0, zeta=0.6).full_poles_rad_s()
        ((-1.2-1.6j), (-1.2+1.6j))
        """
        half = complex(-self.zeta * self.wn_rad_s, self.wn_rad_s * math.sqrt(1 - self.zeta**2))
        return half.conjugate(), half

    def first_order(self) -> FirstOrderPlant:
        """Return k0 a/(s + a) with the s^2 term dropped, a = wn/(2 zeta)."""
        return FirstOrderPlant(self.k0, self.wn_rad_s / (2.0 * self.zeta), self.delay_s)

    def to_dict(self) -> dict[str, Any]:
        """Return the plant as plain JSON/TOML data: its fields."""
        return asdict(self)


def lab_pole_rad_s(
    plant: FirstOrderPlant | SecondOrderPlant | UnderdampedPlant | MotorParameters,
) -> float:
    """Return the pole the guide calls a (the 10a barrier, the crossover against it), rad/s.

    For a second-order plant it is the first-order reduction's pole (L neglected for the
    motor's constants, the s^2 term dropped for an identified plant), as the second-order
    synthesis places the barrier.
    """
    return plant.a if isinstance(plant, FirstOrderPlant) else plant.first_order().a


def natural_form(
    plant: SecondOrderPlant | UnderdampedPlant | MotorParameters,
) -> tuple[float, float]:
    """Return (wn in rad/s, zeta) of a second-order plant's s^2 + 2 zeta wn s + wn^2.

    Real poles too: wn = sqrt(p1 p2) and zeta = (p1 + p2)/(2 wn) >= 1.

    Examples
    --------
    >>> natural_form(SecondOrderPlant(k0=1.0, p1=40.0, p2=160.0))
    (80.0, 1.25)
    """
    _, (c2, c1, c0) = plant.full_coefficients()
    wn = math.sqrt(c0 / c2)
    return wn, c1 / (2.0 * c2 * wn)
