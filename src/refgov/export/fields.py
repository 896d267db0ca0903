"""What the export reads from a set: a small interface, and the one adapter that fills it.

The export needs the rows ``H (m, N)``, ``h (m,)``, the monomial exponents ``(N, n)``, the
positions of the references in the design state, the fallback decay, the lifting's name, a
fingerprint of the parameters, and (for the float32 bound) a box on the ``n`` design
coordinates. :func:`_set_fields` takes an :class:`refgov.quadrotor.design.EnvelopeDesign`, or any
object that carries those fields by name (such as a set object with ``H``, ``h``,
``exponents``, ``reference_index``, ``decay``, ``lifting`` and ``fingerprint``), and returns
them as :class:`ExportSet`. A robust set is just other ``H, h``: nothing is special-cased.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError

__all__ = ["ExportSet", "box_from_rows", "load_sets_npz"]


@dataclass(frozen=True)
class ExportSet:
    """The fields of an admissible set ``{Z : H Z <= h}`` that the C export reads.

    Attributes
    ----------
    H, h
        Rows and bounds over the lifted coordinates ``Z`` (any scaling: normalised on export).
    exponents
        ``(N, n)`` integers: coordinate ``j`` of ``Z`` is ``prod_i z_i ** exponents[j, i]``.
    reference_index
        Positions of the references in ``z``.
    decay
        The fallback factor(s) ``beta`` of ``v+ = beta v``, one per reference.
    lifting
        Name of the lifting (``"full"``, ``"minimal"``), recorded in the manifest.
    fingerprint
        Fingerprint of the parameters the set was computed for.
    box_lower, box_upper
        ``(n,)`` bounds that every admissible ``z`` satisfies (its degree-1 box).
    state_names
        Names of the ``n`` design coordinates (for the header's documentation).
    sample_time
        Sample period the set was designed for, s (None when unknown).
    provenance
        What the set was made for (:func:`refgov.export.provenance.quadrotor_provenance`: the
        vehicle, limits, design, closed loop, frames), recorded in the manifest and the header;
        None when unknown (a bare set object). Not part of :meth:`digest`.
    """

    H: np.ndarray
    h: np.ndarray
    exponents: np.ndarray
    reference_index: tuple[int, ...]
    decay: np.ndarray
    lifting: str
    fingerprint: str
    box_lower: np.ndarray
    box_upper: np.ndarray
    state_names: tuple[str, ...]
    sample_time: float | None = None
    provenance: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        H = np.asarray(self.H, dtype=float)
        h = np.asarray(self.h, dtype=float).reshape(-1)
        exponents = np.asarray(self.exponents)
        if H.ndim != 2 or H.shape[0] != h.shape[0]:
            raise ConfigError(f"set: H must be (m, N) and h (m,), got {H.shape} and {h.shape}")
        if exponents.ndim != 2 or exponents.shape[0] != H.shape[1]:
            raise ConfigError(
                f"set: exponents must be ({H.shape[1]}, n) for {H.shape[1]} lifted coordinates, "
                f"got {exponents.shape}"
            )
        if not np.array_equal(exponents, np.round(exponents)) or np.any(exponents < 0):
            raise ConfigError("set: exponents must be nonnegative integers")
        if np.any(exponents.sum(axis=1) > 2):
            raise ConfigError("set: the C export covers liftings of degree <= 2 only")
        n = exponents.shape[1]
        references = tuple(int(i) for i in self.reference_index)
        if not references or len(set(references)) != len(references) or any(
            not 0 <= i < n for i in references
        ):
            raise ConfigError(f"set: reference_index must be distinct indices in [0, {n})")
        decay = np.broadcast_to(np.asarray(self.decay, dtype=float), (len(references),)).copy()
        lower = np.asarray(self.box_lower, dtype=float).reshape(-1)
        upper = np.asarray(self.box_upper, dtype=float).reshape(-1)
        if lower.shape != (n,) or upper.shape != (n,):
            raise ConfigError(f"set: box_lower and box_upper must have {n} entries")
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(h)) and np.all(np.isfinite(decay))
                and np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ConfigError("set: H, h, decay and the box must be finite")
        if np.any(lower > upper):
            raise ConfigError("set: box_lower must not exceed box_upper")
        names = tuple(str(s) for s in self.state_names)
        if len(names) != n:
            raise ConfigError(f"set: state_names must have {n} entries")
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "exponents", exponents.astype(int))
        object.__setattr__(self, "reference_index", references)
        object.__setattr__(self, "decay", decay)
        object.__setattr__(self, "box_lower", lower)
        object.__setattr__(self, "box_upper", upper)
        object.__setattr__(self, "state_names", names)

    def digest(self) -> str:
        """:func:`refgov.core.sets.admissible.content_digest` of the exported set (the same as the
        ``Z_digest`` of the ``sets.npz`` it came from)."""
        from refgov.core.sets.admissible import content_digest

        return content_digest(self.H, self.h, self.exponents, self.reference_index, self.decay)


def box_from_rows(H: np.ndarray, h: np.ndarray, exponents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the degree-1 coordinates over ``{Z : H Z <= h}`` (LPs), widened slightly.

    Used when a set object carries no box. The widening (``constants.EXPORT_BOX_WIDENING``) absorbs the
    LP tolerance; the exported code checks this box itself, so its exact value only makes the
    float32 governor more or less cautious, never unsound.

    Parameters
    ----------
    H : numpy.ndarray, shape (m, N)
        The rows of the set.
    h : numpy.ndarray, shape (m,)
        Their bounds.
    exponents : numpy.ndarray, shape (N, n)
        The basis's exponents (which lifted coordinates are the degree-1 ones).
    """
    from refgov.core.sets.polyhedron import Polyhedron

    lower, upper = Polyhedron(H, h).coordinate_bounds()
    lo, hi = _degree1_box(exponents, lower, upper)
    widening = constants.EXPORT_BOX_WIDENING
    return lo - widening * (1.0 + np.abs(lo)), hi + widening * (1.0 + np.abs(hi))


def _degree1_box(exponents: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The entries of a lifted box at the degree-1 coordinates, in design-state order."""
    n = exponents.shape[1]
    lo = np.empty(n)
    hi = np.empty(n)
    for i in range(n):
        unit = np.zeros(n, dtype=int)
        unit[i] = 1
        matches = np.flatnonzero(np.all(exponents == unit, axis=1))
        if matches.size != 1:
            raise ConfigError(f"set: coordinate {i} has no degree-1 monomial in the lifting")
        lo[i], hi[i] = lower[int(matches[0])], upper[int(matches[0])]
    return lo, hi


def _set_fields(design_or_set: Any) -> ExportSet:
    """The export's fields from an ``EnvelopeDesign`` or from a set object that carries them.

    An :class:`ExportSet` is returned unchanged. A set object needs ``H``, ``h``, ``exponents``,
    ``reference_index``, ``decay``, ``lifting`` and ``fingerprint`` (a string, or a method
    returning one); ``box_lower``/``box_upper`` (lifted or degree-1), ``state_names`` and
    ``sample_time`` are optional.

    Raises
    ------
    ConfigError
        If a field is missing or malformed.
    """
    if isinstance(design_or_set, ExportSet):
        return design_or_set
    from refgov.export.provenance import quadrotor_provenance
    from refgov.quadrotor.design import REFERENCE_INDEX, STATE_NAMES, EnvelopeDesign

    if isinstance(design_or_set, EnvelopeDesign):
        d = design_or_set
        if d.controller != "paper":  # its state, reference and decay are another loop's
            raise ConfigError(f"the C export takes the paper controller's sets, not the "
                              f"{d.controller} cascade's (docs/px4-cascade.md)")
        exponents = np.asarray(d.Z.exponents)
        lo, hi = _degree1_box(exponents, np.asarray(d.box_lower), np.asarray(d.box_upper))
        return ExportSet(
            H=d.Z.H, h=d.Z.h, exponents=exponents, reference_index=REFERENCE_INDEX,
            decay=np.asarray(d.params.decay_factor), lifting=d.lifting,
            fingerprint=d.params.fingerprint(), box_lower=lo, box_upper=hi,
            state_names=d.state_names, sample_time=float(d.params.Ts),
            provenance=quadrotor_provenance(d.params, d.disturbance),
        )
    from refgov.quadrotor.design_3d_sets import Design3D

    if isinstance(design_or_set, Design3D):  # the 3-D design: 12 states, 3 references, one kappa
        d = design_or_set
        exponents = np.asarray(d.Z.exponents)
        lo, hi = _degree1_box(exponents, np.asarray(d.box_lower), np.asarray(d.box_upper))
        provenance = {**quadrotor_provenance(d.params, d.disturbance), "dimension": 3, "thrust_floor": d.floor}
        from refgov.quadrotor.design import design_fingerprint

        return ExportSet(
            H=d.Z.H, h=d.Z.h, exponents=exponents, reference_index=tuple(d.Z.reference_index),
            decay=np.asarray(d.Z.decay, dtype=float), lifting=d.lifting,
            fingerprint=f"3d:{design_fingerprint(d.params, d.disturbance)}", box_lower=lo, box_upper=hi,
            state_names=d.state_names, sample_time=float(d.params.Ts), provenance=provenance,
        )
    missing = [f for f in ("H", "h", "exponents", "reference_index", "decay", "lifting",
                           "fingerprint") if not hasattr(design_or_set, f)]
    if missing:
        raise ConfigError(f"set: the object has no {', '.join(missing)} (needed by the export)")
    s = design_or_set
    H, h = np.asarray(s.H, dtype=float), np.asarray(s.h, dtype=float)
    exponents = np.asarray(s.exponents)
    fingerprint = s.fingerprint() if callable(s.fingerprint) else s.fingerprint
    lower, upper = getattr(s, "box_lower", None), getattr(s, "box_upper", None)
    if lower is None or upper is None:
        lo, hi = box_from_rows(H, h, exponents)
    elif np.size(lower) == exponents.shape[0] and exponents.shape[0] != exponents.shape[1]:
        lo, hi = _degree1_box(exponents, np.asarray(lower, float), np.asarray(upper, float))
    else:
        lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    names = getattr(s, "state_names", None)
    if names is None:
        names = STATE_NAMES if exponents.shape[1] == len(STATE_NAMES) else tuple(
            f"z{i}" for i in range(exponents.shape[1]))
    return ExportSet(
        H=H, h=h, exponents=exponents, reference_index=tuple(s.reference_index),
        decay=np.asarray(s.decay, dtype=float), lifting=str(s.lifting),
        fingerprint=str(fingerprint), box_lower=lo, box_upper=hi, state_names=tuple(names),
        sample_time=getattr(s, "sample_time", None), provenance=getattr(s, "provenance", None),
    )


def load_sets_npz(path: str | Path, fingerprint: str, lifting: str, decay: float,
                  provenance: dict[str, Any] | None = None) -> ExportSet:
    """``O_inf,Z`` of a ``sets.npz`` (``refgov design --out``), checked against the config.

    Parameters
    ----------
    path
        The file (docs/sets-npz.md).
    fingerprint, lifting, decay
        What the config gives: the parameters' fingerprint, the lifting and the fallback decay.
        The file must carry the same (files without a fingerprint cannot be matched and are
        refused).
    provenance
        The config's record (:func:`refgov.export.provenance.quadrotor_provenance`), which the
        matching fingerprint vouches for.

    Returns
    -------
    ExportSet

    Raises
    ------
    ConfigError
        If the file cannot be read, lacks an array, or was made for other parameters.
    """
    from refgov.io.inputs import read_npz
    from refgov.quadrotor.design import STATE_NAMES

    required = ("Z_H", "Z_h", "Z_exponents", "Z_box_lower", "Z_box_upper", "reference_index",
                "decay", "lifting")
    arrays = read_npz(path, "--sets file")  # the one input boundary: size, zip, no pickles
    missing = [name for name in required if name not in arrays]
    if missing:
        raise ConfigError(f"--sets {path}: no {', '.join(missing)} (not a refgov sets.npz)")
    for name in ("Z_H", "Z_h", "Z_exponents", "Z_box_lower", "Z_box_upper", "reference_index", "decay"):
        if not (np.issubdtype(arrays[name].dtype, np.number) or arrays[name].dtype == bool):
            raise ConfigError(f"--sets {path}: '{name}' holds {arrays[name].dtype} values, not numbers "
                              "(not a refgov sets.npz)")
    if not np.issubdtype(arrays["reference_index"].dtype, np.integer) or arrays["reference_index"].ndim != 1:
        raise ConfigError(f"--sets {path}: 'reference_index' must be a list of integers, got "
                          f"{arrays['reference_index'].dtype} of shape {arrays['reference_index'].shape} "
                          "(not a refgov sets.npz)")
    if np.size(arrays["decay"]) != 1:
        raise ConfigError(f"--sets {path}: 'decay' must be one number, got shape "
                          f"{np.shape(arrays['decay'])} (not a refgov sets.npz)")
    if "fingerprint" not in arrays:
        raise ConfigError(f"--sets {path} has no parameter fingerprint: write it again with "
                          "refgov design --out to export it")
    if str(arrays["fingerprint"]) != fingerprint:
        raise ConfigError(f"--sets {path} was computed for other parameters than the config's "
                          f"(fingerprint {str(arrays['fingerprint'])[:12]}, config "
                          f"{fingerprint[:12]})")
    if str(arrays["lifting"]) != lifting:
        raise ConfigError(f"--sets {path} holds the {str(arrays['lifting'])} lifting, not "
                          f"--lifting {lifting}")
    if not np.allclose(np.asarray(arrays["decay"], dtype=float), decay, rtol=0.0, atol=1e-15):
        raise ConfigError(f"--sets {path}: decay {float(arrays['decay'])} does not match the "
                          f"config's decay factor {decay}")
    exponents = np.asarray(arrays["Z_exponents"])
    if exponents.ndim != 2 or any(np.shape(arrays[f"Z_box_{side}"]) != (exponents.shape[0],)
                                  for side in ("lower", "upper")):
        raise ConfigError(f"--sets {path}: 'Z_exponents' {exponents.shape} and the box "
                          f"{np.shape(arrays['Z_box_lower'])}, {np.shape(arrays['Z_box_upper'])} do "
                          "not fit together (not a refgov sets.npz)")
    lo, hi = _degree1_box(exponents, np.asarray(arrays["Z_box_lower"], float),
                          np.asarray(arrays["Z_box_upper"], float))
    names = tuple(str(s) for s in arrays.get("state_names", np.array(STATE_NAMES)))
    return ExportSet(
        H=arrays["Z_H"], h=arrays["Z_h"], exponents=exponents,
        reference_index=tuple(int(i) for i in arrays["reference_index"]),
        decay=np.asarray(arrays["decay"], dtype=float), lifting=lifting,
        fingerprint=fingerprint, box_lower=lo, box_upper=hi, state_names=names,
        sample_time=None if provenance is None else provenance["sample_time_s"], provenance=provenance,
    )
