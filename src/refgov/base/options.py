"""The named choices of refgov, defined once and shared by the library and the command line.

Each choice is a ``str`` enum, so a member compares equal to its plain string (``KappaMethod.exact
== "exact"``) and library functions accept either. :func:`choose` turns user input into a member,
and every typo gets the same one-sentence :class:`~refgov.base.errors.ConfigError` wherever it is made.
"""

from __future__ import annotations

from enum import Enum
from typing import Any, TypeVar

from refgov.base.errors import ConfigError

__all__ = [
    "Backend",
    "GovernorName",
    "Initialisation",
    "KappaMethod",
    "Layout",
    "Lifting",
    "MismatchModel",
    "PlantName",
    "Precision",
    "RateFeedback",
    "ReferenceDecay",
    "ThrustLaw",
    "choose",
    "values",
]


class KappaMethod(str, Enum):
    """How the governor finds its kappa each step: closed form, or the paper's bisection."""

    exact = "exact"
    bisection = "bisection"


class GovernorName(str, Enum):
    """What sets the reference each sample: the paper's governor, a command governor on the same
    set, the classic governor without lifting, an autopilot's acceleration clamp, nothing, the
    explicit reference governor, or a control-barrier-function filter."""

    rg = "rg"
    cg = "cg"
    linear_rg = "linear-rg"
    clamp = "clamp"
    none = "none"
    erg = "erg"
    cbf = "cbf"


class Backend(str, Enum):
    """Which implementation runs the governor's step: the Python governor ("auto": numba when
    installed, else NumPy) or its C export built with the host compiler (float64 or float32)."""

    auto = "auto"
    numpy = "numpy"
    numba = "numba"
    c = "c"
    c_float32 = "c-float32"


class Precision(str, Enum):
    """Floating-point type of the exported C governor (``refgov_real``)."""

    float32 = "float32"
    float64 = "float64"


class Lifting(str, Enum):
    """Which monomials the lifted state holds: all of degree <= 2 (the paper's), or the
    smallest set closed under the dynamics that holds the constraints' monomials."""

    full = "full"
    minimal = "minimal"


class PlantName(str, Enum):
    """What is flown: the design model, the full nonlinear rigid body, RotorPy, or crazyflow."""

    design = "design"
    nonlinear = "nonlinear"
    rotorpy = "rotorpy"
    crazyflow = "crazyflow"


class Layout(str, Enum):
    """Rotor layout of the mixing matrix: rotors on the body axes ('+', Eq. 33) or turned 45 deg."""

    plus = "plus"
    x = "x"


class ReferenceDecay(str, Enum):
    """Reading of Eq. (36): ``v+ = beta v`` per sample, or ``v' = -beta v`` discretised exactly."""

    discrete = "discrete"
    continuous = "continuous"


class Initialisation(str, Enum):
    """The governor's first sample: the paper's minimisation, the update law's exact kappa from an
    admissible anchor (the current velocity, then 0), or the update law from v(-1) = 0."""

    minimise = "minimise"
    segment = "segment"
    update = "update"


class ThrustLaw(str, Enum):
    """Altitude loop of the nonlinear plant: exact tilt compensation, or Eq. (10) plus feedback."""

    tilt_compensated = "tilt-compensated"
    eq10 = "eq10"


class MismatchModel(str, Enum):
    """What a robust design bounds besides the wind: nothing, the full rigid body's difference
    from the design model, or that and RotorPy's vehicle (its rotor-speed lag and 1 kHz loop), or
    crazyflow's Crazyflie (its asymmetric rotor law and 500 Hz loop)."""

    none = "none"
    nonlinear = "nonlinear"
    rotorpy = "rotorpy"
    crazyflow = "crazyflow"


class InnerLoopLaw(str, Enum):
    """The rigid body's attitude loop: the paper's (Euler pitch/roll, body rates), or the
    heading-independent tilt loop (:mod:`refgov.quadrotor.tilt_loop`)."""

    paper = "paper"
    tilt = "tilt"


class RateFeedback(str, Enum):
    """What the inner loop feeds back as p, q: body rates (a gyro) or the exact Euler rates."""

    body = "body"
    euler = "euler"


E = TypeVar("E", bound=Enum)


def values(kind: type[Enum]) -> tuple[str, ...]:
    """The plain strings of a choice, in definition order."""
    return tuple(str(member.value) for member in kind)  # type: ignore[attr-defined]


def choose(kind: type[E], value: Any, name: str) -> E:
    """The member of ``kind`` named by ``value`` (a member or its string).

    Raises
    ------
    ConfigError
        ``"'<name>' must be one of a, b; got 'c'."`` for anything else.
    """
    if isinstance(value, kind):
        return value
    if isinstance(value, str):
        for member in kind:
            if member.value == value:
                return member
    raise ConfigError(f"'{name}' must be one of {', '.join(values(kind))}; got {value!r}.")
