"""The 3-D design's sets, O_inf,Z1 and O_inf,Z, computed and cached (docs/design-3d.md).

The model, its rows and the proof that they keep the envelope are
:mod:`refgov.quadrotor.design_3d`; this module runs the steps of docs/design.md section 3 on
them (:func:`compute_design_3d`) and keeps the result in the disk cache like the planar design
(:func:`design_envelope_3d`: keyed on the parameters, the lifting, the tolerances, refgov's
version, the design sources and the 3-D modules' own source; checked when read, so a corrupt
or stale file is recomputed, never used). With a wind ``disturbance`` both compute the robust 3-D
sets of :mod:`refgov.quadrotor.robust_3d` instead, cached under a key with the disturbance.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base import constants
from refgov.base.errors import CacheError, ConfigError
from refgov.base.options import Backend, KappaMethod, Lifting, choose
from refgov.base.threads import one_blas_thread
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.lifting import lifted_dynamics, minimal_basis
from refgov.core.monomials import MonomialBasis, box_constraint_rows, monomial_basis
from refgov.core.polynomials import polynomial_constraint_rows
from refgov.core.sets.admissible import AdmissibleSet
from refgov.core.sets.moas import maximal_admissible_set
from refgov.io.cache import CacheSetting, cache_key, read_entry, resolve_cache_dir, write_entry
from refgov.quadrotor.design_3d import (
    FLOORS,
    N3,
    REFERENCE_INDEX_3D,
    STATE_NAMES_3D,
    design_system_3d,
    linear_constraint_rows_3d,
    thrust_band_polynomials,
)
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["Design3D", "PLANT_TO_DESIGN_3D", "compute_design_3d", "design_3d_cache_key", "design_envelope_3d"]

#: Positions in the plant state ``s`` (12) of the governor's ``x`` (9, ``z`` without the references).
PLANT_TO_DESIGN_3D: tuple[int, ...] = (2, 3, 4, 5, 6, 7, 9, 10, 11)


@dataclass(frozen=True)
class Design3D:
    """The 3-D design's two sets and what produced them.

    Attributes
    ----------
    params : QuadrotorParameters
    lifting : str
        ``"full"`` (90 lifted coordinates) or ``"minimal"``.
    Z1, Z : AdmissibleSet
        ``O_inf,Z1`` over ``z`` (12) and ``O_inf,Z`` over its lift, references at
        :data:`REFERENCE_INDEX_3D`, decay ``params.decay_factor``.
    box_lower, box_upper : ndarray
        The box of every lifted coordinate over ``O_inf,Z1``.
    from_cache : bool
        Whether the sets came from the disk cache (their ``seconds`` are then those of the
        original computation).
    floor : str
        The thrust floor's rows, ``"linear"`` or ``"exact"`` (:mod:`refgov.quadrotor.design_3d`,
        row 4).
    robust : RobustInfo or None
        For the robust 3-D design (:mod:`refgov.quadrotor.robust_3d`): the wind it holds against,
        its bounds and margins; None for the nominal design.
    """

    params: QuadrotorParameters
    lifting: str
    Z1: AdmissibleSet
    Z: AdmissibleSet
    box_lower: np.ndarray = field(repr=False)
    box_upper: np.ndarray = field(repr=False)
    from_cache: bool = False
    floor: str = "linear"
    robust: Any = None

    @property
    def state_names(self) -> tuple[str, ...]:
        """The names of the design state's coordinates."""
        return STATE_NAMES_3D

    @property
    def plant_to_design(self) -> np.ndarray:
        """Positions in the 3-D plant state of the governor's ``x`` (``z`` without the
        references): ``[v_x, theta, q, v_y, phi, p, v_z, w, w']``."""
        return np.array(PLANT_TO_DESIGN_3D)

    @property
    def velocity_index(self) -> tuple[int, int, int]:
        """Positions of ``v_x, v_y, v_z`` in the governor's ``x``."""
        return (0, 3, 6)

    def reference_governor(
        self, kappa_method: str | KappaMethod = "exact", backend: str | Backend = "auto"
    ) -> PolynomialReferenceGovernor:
        """The governor on ``O_inf,Z`` (:meth:`PolynomialReferenceGovernor.from_set`): its
        ``step(x, v_prev, v_nom)`` takes ``x`` = ``z`` without the references (9) and ``v`` (3)."""
        return PolynomialReferenceGovernor.from_set(self.Z, kappa_method=kappa_method, backend=backend)

    def summary(self) -> dict[str, Any]:
        """The sets' sizes, times and digests."""
        out = {"Z1": self.Z1.summary(), "Z": self.Z.summary(), "lifting": self.lifting,
               "dimension": 3, "floor": self.floor, "from_cache": self.from_cache}
        if self.robust is not None:
            out["disturbance"] = self.robust.to_dict()
        return out

    @property
    def disturbance(self) -> Any:
        """What the design protects against (a DisturbanceSpec; None: nominal)."""
        return None if self.robust is None else self.robust.spec


def compute_design_3d(
    params: QuadrotorParameters,
    lifting: str | Lifting = "minimal",
    progress: Callable[[str], None] | None = None,
    floor: str = "linear",
    disturbance: Any = None,
) -> Design3D:
    """Both sets of the 3-D design, from scratch (the steps of docs/design.md section 3).

    1. ``O_inf,Z1``: the MOAS of :func:`design_system_3d` under :func:`linear_constraint_rows_3d`;
    2. its bounding box (two LPs per coordinate), the monomials' boxes by interval products;
    3. ``O_inf,Z``: the MOAS of the lift (Eq. 38) under the quadratic thrust rows
       (:func:`thrust_band_polynomials`), the linear rows on the degree-1 coordinates and the
       box rows.

    Parameters
    ----------
    params : QuadrotorParameters
    lifting : {"minimal", "full"}, default "minimal"
        The lift: the monomials reachable from the rows' under the dynamics, or all 78 of
        degree 2 (both admit the same real states).
    progress : callable, optional
        Called with a short label as each set starts.
    floor : {"linear", "exact"}, default "linear"
        The thrust floor's rows (:mod:`refgov.quadrotor.design_3d`, row 4): the linear one
        (faster), or the exact quadratic.
    disturbance : DisturbanceSpec, optional
        A horizontal wind box: the robust 3-D sets
        (:func:`refgov.quadrotor.robust_3d.compute_robust_design_3d`); None or an empty spec:
        the nominal ones.

    Returns
    -------
    Design3D

    Raises
    ------
    ConfigError
        Torques not linear in the state (:func:`refgov.quadrotor.design_3d.thrust_split`), a
        bad ``lifting`` or ``floor``, a disturbance other than wind.
    refgov.base.errors.DisturbanceTooLargeError
        A wind too large for any robust set.
    """
    if floor not in FLOORS:
        raise ConfigError(f"floor must be one of {', '.join(FLOORS)}, got {floor!r}")
    if disturbance is not None and not disturbance.is_none:
        from refgov.quadrotor.robust_3d import compute_robust_design_3d

        return compute_robust_design_3d(params, disturbance, lifting, progress, floor)
    lifting = choose(Lifting, lifting, "lifting").value
    say = progress or (lambda _msg: None)
    A = design_system_3d(params)
    H1, h1 = linear_constraint_rows_3d(params, floor)
    say("O_inf,Z1 (3-D)")
    start = time.perf_counter()
    set_z1 = maximal_admissible_set(A, H1, h1)
    lower, upper = set_z1.polyhedron.coordinate_bounds()
    Z1 = _admissible("Z1", set_z1, A, np.eye(N3, dtype=int), params, time.perf_counter() - start)

    band = thrust_band_polynomials(params, floor)
    if lifting == "full":
        basis = monomial_basis(N3, 2)
    else:
        seeds = np.vstack([np.eye(N3, dtype=int), band.exponents[band.exponents.sum(axis=1) > 0]])
        basis = minimal_basis(A, seeds)
    start = time.perf_counter()
    Phi = lifted_dynamics(A, basis)
    H_q, h_q = polynomial_constraint_rows(band.coefficients, band.exponents, -np.inf, 0.0, basis)
    H1_lifted = np.zeros((H1.shape[0], basis.size))
    for j in range(N3):
        H1_lifted[:, basis.index(tuple(int(i == j) for i in range(N3)))] = H1[:, j]
    H_box, h_box, box_lo, box_hi = box_constraint_rows(basis, lower, upper)
    say("O_inf,Z (3-D)")
    set_z = maximal_admissible_set(Phi, np.vstack([H_q, H1_lifted, H_box]),
                                   np.concatenate([h_q, h1, h_box]))
    Z = _admissible("Z", set_z, Phi, basis.exponents, params, time.perf_counter() - start)
    return Design3D(params, lifting, Z1, Z, box_lo, box_hi, floor=floor)


def _admissible(name: str, result: Any, dynamics: np.ndarray, exponents: np.ndarray,
                params: QuadrotorParameters, seconds: float) -> AdmissibleSet:
    poly = result.polyhedron
    return AdmissibleSet(
        H=np.asarray(poly.H, dtype=float), h=np.asarray(poly.h, dtype=float),
        basis=MonomialBasis(np.asarray(exponents, dtype=int)), dynamics=np.asarray(dynamics, dtype=float),
        reference_index=REFERENCE_INDEX_3D, decay=(params.decay_factor,) * 3, name=name,
        t_star=int(result.t_star), rows_total=int(result.rows_total), seconds=float(seconds),
    )


def design_3d_cache_key(params: QuadrotorParameters, lifting: str, floor: str = "linear",
                        disturbance: Any = None) -> str:
    """Key of a 3-D design: the parameters, the lifting, the tolerances, refgov's version, the
    design sources (:func:`refgov.io.cache.cache_key`, whose list holds the 3-D modules) and,
    for a robust one, the disturbance's fingerprint.

    Parameters
    ----------
    params : QuadrotorParameters
    lifting : str
    floor : str
    disturbance : DisturbanceSpec, optional

    Returns
    -------
    str
    """
    parts = ["design-3d", params.fingerprint(), str(lifting), str(floor), repr(constants.REDUNDANCY_TOL),
             repr(constants.LP_FEASIBILITY_TOL), repr(constants.MAX_MOAS_ITERATIONS)]
    if disturbance is not None and not disturbance.is_none:  # the nominal keys stay as they were
        parts.append(disturbance.fingerprint())
    return cache_key(parts)


_FIELDS = ("H", "h", "A", "exponents", "t_star", "rows_total", "seconds")


def _arrays(design: Design3D) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {"box_lower": design.box_lower, "box_upper": design.box_upper}
    for s in (design.Z1, design.Z):
        values = {"H": s.H, "h": s.h, "A": s.dynamics, "exponents": s.exponents, "t_star": s.t_star,
                  "rows_total": s.rows_total, "seconds": s.seconds}
        out.update({f"{s.name}_{f}": np.asarray(values[f]) for f in _FIELDS})
    if design.robust is not None:
        out["robust"] = np.array(json.dumps(design.robust.to_dict(), sort_keys=True))
    return out


def _load(path: Path, key: str, params: QuadrotorParameters, lifting: str, floor: str) -> Design3D:
    """Read a cache file; :class:`CacheError` if it is corrupt, stale or inconsistent."""
    arrays = read_entry(path, key)
    try:
        sets = {}
        for name in ("Z1", "Z"):
            v = {f: arrays[f"{name}_{f}"] for f in _FIELDS}
            sets[name] = AdmissibleSet(
                H=v["H"], h=v["h"], basis=MonomialBasis(v["exponents"].astype(int)), dynamics=v["A"],
                reference_index=REFERENCE_INDEX_3D, decay=(params.decay_factor,) * 3, name=name,
                t_star=int(v["t_star"]), rows_total=int(v["rows_total"]), seconds=float(v["seconds"]),
            )
        robust = None
        if "robust" in arrays:
            from refgov.quadrotor.robust import RobustInfo

            robust = RobustInfo.from_dict(json.loads(str(arrays["robust"])))
        return Design3D(params, lifting, sets["Z1"], sets["Z"], arrays["box_lower"], arrays["box_upper"],
                        from_cache=True, floor=floor, robust=robust)
    except KeyError as exc:
        raise CacheError(f"{path}: missing array {exc}") from exc
    except ValueError as exc:  # an AdmissibleSet whose pieces do not fit together
        raise CacheError(f"{path}: {exc}") from exc


def design_envelope_3d(
    params: QuadrotorParameters,
    lifting: str | Lifting = "minimal",
    *,
    cache: CacheSetting = None,
    progress: Callable[[str], None] | None = None,
    floor: str = "linear",
    disturbance: Any = None,
) -> Design3D:
    """Both 3-D sets, from the disk cache when a valid entry exists, else computed (and cached).

    Parameters
    ----------
    params : QuadrotorParameters
    lifting : {"minimal", "full"}, default "minimal"
    cache : bool, str, os.PathLike or None
        As for :func:`refgov.quadrotor.design.design_envelope`: None uses ``$REFGOV_CACHE_DIR``
        when it is set and no disk cache otherwise, True the per-user folder, a path that
        folder, False nothing.
    progress : callable, optional
        Called with a short label as each set starts (when computed).
    floor : {"linear", "exact"}, default "linear"
        As for :func:`compute_design_3d`.
    disturbance : DisturbanceSpec, optional
        As for :func:`compute_design_3d` (the robust 3-D sets, cached under their own key).

    Returns
    -------
    Design3D

    Raises
    ------
    ConfigError, refgov.base.errors.DisturbanceTooLargeError
        As :func:`compute_design_3d`.

    Notes
    -----
    A disk cache that cannot be written is not an error: the sets are returned all the same.
    """
    lifting = choose(Lifting, lifting, "lifting").value
    if floor not in FLOORS:
        raise ConfigError(f"floor must be one of {', '.join(FLOORS)}, got {floor!r}")
    if disturbance is not None and disturbance.is_none:
        disturbance = None
    key = design_3d_cache_key(params, lifting, floor, disturbance)
    folder = resolve_cache_dir(cache)
    path = None if folder is None else folder / f"design-3d-{key}.npz"
    if path is not None and path.exists():
        try:
            cached = _load(path, key, params, lifting, floor)
            if (cached.robust is None) == (disturbance is None):
                return cached
        except CacheError:
            pass  # corrupt or stale: recompute and overwrite
    with one_blas_thread():  # small matrices: a second BLAS thread only waits (base.threads)
        result = compute_design_3d(params, lifting, progress, floor, disturbance)
    if path is not None:
        write_entry(path, key, _arrays(result))
    return result
