"""The quadrotor's two admissible sets (paper Sec. III C, docs/design.md section 3).

1. ``O_inf,Z1``: the MOAS of the 8-state design system ``z = [X_lon, v_lon, X_lat, v_lat]``
   (exact ZOH discretisation of Eq. 35 with v held, plus the reference decay of Eq. 36) under
   linear constraints that every admissible state also meets: pitch and roll bounds and
   ``|tau_1|, |tau_2| <= l T_max`` (implied by ``T_i in [0, T_max]``).
2. ``O_inf,Z``: the MOAS of the lifted system ``Z = [z, z^[2]]`` (Eq. 38, exact and linear) under
   the rotor-thrust rows of Eq. (34) (linear in Z), the angle rows, and box rows that bound every
   lifted coordinate over ``O_inf,Z1`` (LPs for z_i, interval products for the monomials).

Both are :class:`refgov.core.sets.AdmissibleSet` objects (rows, basis, dynamics, reference index and
decay together). A design is cached (:mod:`refgov.io.cache`): on disk when asked (``cache=``), keyed
by the inputs, refgov's version and the design modules' source, written atomically and checked
when read (key, layout, checksum), so a corrupt or stale file is recomputed, never used; and in
memory for the life of the process. :meth:`EnvelopeDesign.save` writes the ``sets.npz`` layout
documented in ``docs/sets-npz.md``.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from refgov.base import constants
from refgov.io.cache import CacheSetting, cache_key, default_cache_dir, read_entry, resolve_cache_dir, write_entry
from refgov.base.errors import CacheError, ConfigError
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.lifting import lifted_dynamics, minimal_basis
from refgov.core.monomials import MonomialBasis, box_constraint_rows, monomial_basis
from refgov.core.polynomials import polynomial_constraint_rows
from refgov.base.options import Backend, KappaMethod, Lifting, choose
from refgov.base.threads import one_blas_thread
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.loop import ClosedLoop, paper_loop
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    angle_constraint_rows,
    design_thrust_bounds,
    tilt_constraint_rows,
    torque_constraint_rows,
)
from refgov.io.results import save_npz
from refgov.core.sets.admissible import AdmissibleSet
from refgov.core.sets.moas import maximal_admissible_set

if TYPE_CHECKING:
    from refgov.quadrotor.robust import DisturbanceSpec, RobustInfo

__all__ = [
    "EnvelopeDesign",
    "LIFTINGS",
    "PAPER_SET_SIZES",
    "REFERENCE_INDEX",
    "STATE_NAMES",
    "compute_envelope_design",
    "default_cache_dir",
    "design_cache_key",
    "design_envelope",
    "linear_constraint_rows",
]

#: Names of the design state's coordinates, in order (docs/architecture.md).
STATE_NAMES: tuple[str, ...] = ("v_x", "theta", "q", "v_lon", "v_y", "phi", "p", "v_lat")
#: The same positions for a design of the tilt loop (``inner_loop = "tilt"``): the world-frame
#: tilt tangents and their rates (:mod:`refgov.quadrotor.tilt_loop`) in place of the angles.
TILT_STATE_NAMES: tuple[str, ...] = ("v_x", "t_x", "t_x'", "v_lon", "v_y", "-t_y", "-t_y'", "v_lat")
#: ... and with motor lag (a vehicle with ``tau_m``), the two lag states after them: the tilt
#: accelerations ``t_x''``, ``-t_y''`` the applied torques give (:mod:`refgov.quadrotor.motor_lag`).
TILT_LAG_STATE_NAMES: tuple[str, ...] = TILT_STATE_NAMES + ("a_lon", "a_lat")

#: Positions of the references v_lon, v_lat in the design state.
REFERENCE_INDEX: tuple[int, int] = (3, 7)

#: The paper's reported set sizes (Sec. IV), shown beside ours, never asserted.
PAPER_SET_SIZES: dict[str, dict[str, int]] = {
    "Z1": {"t_star": 84, "rows": 252},
    "Z": {"t_star": 142, "rows": 390},
}

LIFTINGS: tuple[str, ...] = tuple(m.value for m in Lifting)

@dataclass(frozen=True)
class EnvelopeDesign:
    """Both sets of the quadrotor design, and what produced them.

    Attributes
    ----------
    params : QuadrotorParameters
    lifting : str
        ``"full"`` or ``"minimal"``.
    Z1, Z : AdmissibleSet
        ``O_inf,Z1`` over ``z`` and ``O_inf,Z`` over the lift; both with
        ``reference_index = REFERENCE_INDEX`` and ``decay = params.decay_factor``.
    box_lower, box_upper : ndarray
        The box of every lifted coordinate over ``O_inf,Z1`` (the box rows of ``O_inf,Z``).
    from_cache : bool
        Whether the sets came from the disk cache (their ``seconds`` are then those of the
        original computation).
    robust : RobustInfo or None
        For a robust design (:mod:`refgov.quadrotor.robust`): what it protects against and
        what it cost; None for the nominal design.
    loop : ClosedLoop or None
        The controller's closed loop the sets were computed for (:mod:`refgov.quadrotor.loop`);
        None: the paper's.
    """

    params: QuadrotorParameters
    lifting: str
    Z1: AdmissibleSet
    Z: AdmissibleSet
    box_lower: np.ndarray = field(repr=False)
    box_upper: np.ndarray = field(repr=False)
    from_cache: bool = False
    robust: RobustInfo | None = None
    loop: ClosedLoop | None = field(default=None, repr=False)

    @property
    def controller(self) -> str:
        """The controller the sets are for: ``"paper"`` or ``"px4"``."""
        return "paper" if self.loop is None else self.loop.name

    @property
    def state_names(self) -> tuple[str, ...]:
        """The names of the design state's coordinates."""
        if self.loop is not None:
            return self.loop.state_names
        if getattr(self.disturbance, "inner_loop", "paper") == "tilt":
            return TILT_LAG_STATE_NAMES if self.Z1.dynamics.shape[0] == 10 else TILT_STATE_NAMES
        return STATE_NAMES

    @property
    def reference_index(self) -> tuple[int, ...]:
        """Positions of the governed reference in the design state."""
        return self.Z.reference_index

    @property
    def disturbance(self) -> DisturbanceSpec | None:
        """What the design protects against (None: nominal)."""
        return None if self.robust is None else self.robust.spec

    def fingerprint(self) -> str:
        """:func:`design_fingerprint` of this design's parameters and disturbance."""
        base = design_fingerprint(self.params, self.disturbance)
        if self.loop is None or not self.loop.fingerprint:
            return base
        return hashlib.sha256(f"{base}|{self.loop.fingerprint}".encode()).hexdigest()

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the ``sets.npz`` layout (docs/sets-npz.md), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (conventionally ``sets.npz``).
        """
        arrays: dict[str, np.ndarray] = {"state_names": np.array(self.state_names)}
        for s in (self.Z1, self.Z):
            arrays[f"{s.name}_H"] = s.H
            arrays[f"{s.name}_h"] = s.h
            arrays[f"{s.name}_A"] = s.dynamics
            arrays[f"{s.name}_exponents"] = s.exponents
            arrays[f"{s.name}_t_star"] = np.array(s.t_star)
            arrays[f"{s.name}_rows_total"] = np.array(s.rows_total)
            arrays[f"{s.name}_seconds"] = np.array(s.seconds)
            arrays[f"{s.name}_digest"] = np.array(s.digest())  # the content, beside the inputs
        arrays["Z_box_lower"] = self.box_lower
        arrays["Z_box_upper"] = self.box_upper
        arrays["reference_index"] = np.array(self.reference_index)
        arrays["decay"] = np.array(self.params.decay_factor if self.loop is None else self.Z.decay[0])
        if self.loop is not None and self.loop.name != "paper":
            arrays["controller"] = np.array(self.loop.name)
        arrays["lifting"] = np.array(self.lifting)
        arrays["fingerprint"] = np.array(self.fingerprint())  # matched by `export --sets`
        if self.robust is not None:
            arrays["disturbance"] = np.array(json.dumps(self.robust.to_dict(), sort_keys=True))
        return save_npz(path, arrays)

    def reference_governor(
        self, kappa_method: str | KappaMethod = "exact", backend: str | Backend = "auto"
    ) -> PolynomialReferenceGovernor:
        """The generic governor on ``O_inf,Z`` (:meth:`PolynomialReferenceGovernor.from_set`).

        Parameters
        ----------
        kappa_method : {"exact", "bisection"}, default "exact"
            How the governor finds kappa.
        backend : {"auto", "numpy", "numba"}, default "auto"
            The kernels of the online step.
        """
        return PolynomialReferenceGovernor.from_set(self.Z, kappa_method=kappa_method, backend=backend)

    def summary(self) -> dict[str, Any]:
        """The ``refgov design --json`` object."""
        out = {
            "Z1": self.Z1.summary(),
            "Z": self.Z.summary(),
            "lifting": self.lifting,
            "from_cache": self.from_cache,
            "paper": PAPER_SET_SIZES,
        }
        if self.loop is not None and self.loop.name != "paper":
            out["controller"] = self.loop.name
        if self.robust is not None:
            out["disturbance"] = self.robust.to_dict()
        return out


def design_fingerprint(params: QuadrotorParameters, disturbance: DisturbanceSpec | None = None) -> str:
    """The parameters' fingerprint, combined with the disturbance's for a robust design (what
    ``sets.npz`` records, so a file can be matched with the config it came from)."""
    base = params.fingerprint()
    if disturbance is None or disturbance.is_none:
        return base
    return hashlib.sha256(f"{base}|{disturbance.fingerprint()}".encode()).hexdigest()


def linear_constraint_rows(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``H z <= h`` of the linear constraints for ``O_inf,Z1`` over the design state.

    Pitch and roll bounds, the tilt polygon when ``params.tilt_max`` is given (none otherwise:
    :func:`refgov.quadrotor.thrust.tilt_constraint_rows`, sound by the proof there), and
    ``|tau_1|, |tau_2| <= l T_max`` where those torques are linear in ``z`` (see
    :func:`refgov.quadrotor.thrust.torque_constraint_rows`).
    """
    H_a, h_a = angle_constraint_rows(params)
    H_tilt, h_tilt = tilt_constraint_rows(params)
    H_t, h_t = torque_constraint_rows(params)
    return np.vstack([H_a, H_tilt, H_t]), np.concatenate([h_a, h_tilt, h_t])


def design_cache_key(
    params: QuadrotorParameters, lifting: str, disturbance: DisturbanceSpec | None = None,
    loop: ClosedLoop | None = None,
) -> str:
    """Key of a design: the parameters, lifting, disturbance and tolerances, refgov's version and
    the source code of the design modules (:func:`refgov.io.cache.cache_key`)."""
    parts = [
        params.fingerprint(),
        str(lifting),
        repr(constants.REDUNDANCY_TOL),
        repr(constants.LP_FEASIBILITY_TOL),
        repr(constants.MAX_MOAS_ITERATIONS),
    ]
    if disturbance is not None and not disturbance.is_none:
        parts.append(disturbance.fingerprint())
    if loop is not None and loop.fingerprint:  # the paper's loop keeps its keys
        parts.append(loop.fingerprint)
    return cache_key(parts)



_SET_FIELDS = ("H", "h", "A", "exponents", "t_star", "rows_total", "seconds")


def _set_arrays(s: AdmissibleSet) -> dict[str, np.ndarray]:
    values = {"H": s.H, "h": s.h, "A": s.dynamics, "exponents": s.exponents,
              "t_star": s.t_star, "rows_total": s.rows_total, "seconds": s.seconds}
    return {f"{s.name}_{f}": np.asarray(values[f]) for f in _SET_FIELDS}


def _cache_arrays(design: EnvelopeDesign) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    for s in (design.Z1, design.Z):
        arrays.update(_set_arrays(s))
    arrays["box_lower"] = design.box_lower
    arrays["box_upper"] = design.box_upper
    if design.robust is not None:
        arrays["robust"] = np.array(json.dumps(design.robust.to_dict(), sort_keys=True))
    return arrays


def _admissible(name: str, loop: ClosedLoop, H: np.ndarray, h: np.ndarray,
                dynamics: np.ndarray, exponents: np.ndarray, t_star: int, rows_total: int,
                seconds: float) -> AdmissibleSet:
    return AdmissibleSet(
        H=np.asarray(H, dtype=float), h=np.asarray(h, dtype=float),
        basis=MonomialBasis(np.asarray(exponents, dtype=int)), dynamics=dynamics,
        reference_index=loop.reference_index, decay=loop.decay,
        name=name, t_star=t_star, rows_total=rows_total, seconds=seconds,
    )


def _load_cached(
    path: Path, key: str, params: QuadrotorParameters, lifting: str, loop: ClosedLoop | None = None
) -> EnvelopeDesign:
    """Read a cache file (:func:`refgov.io.cache.read_entry`); raise :class:`CacheError` if it is
    corrupt or stale."""
    arrays = read_entry(path, key)
    described = paper_loop(params) if loop is None else loop
    try:
        # The design state: the loop's, or with motor lag (the tilt design of a vehicle with
        # tau_m) the paper's 8 coordinates and the 2 lag states.
        n_state = int(np.shape(arrays["Z1_A"])[0]) if "Z1_A" in arrays else described.n
        if n_state != described.n and not (loop is None and params.tau_m is not None and n_state == 10):
            raise CacheError(f"{path}: a design state of {n_state} coordinates for this loop")
        sets = {}
        for name in ("Z1", "Z"):
            v = {f: arrays[f"{name}_{f}"] for f in _SET_FIELDS}
            H, h, A, E = v["H"], v["h"], v["A"], v["exponents"]
            if H.ndim != 2 or H.shape != (h.shape[0], A.shape[0]) or E.shape != (A.shape[0], n_state):
                raise CacheError(f"{path}: inconsistent shapes for {name}")
            sets[name] = _admissible(name, described, H, h, A, E.astype(int), int(v["t_star"]),
                                     int(v["rows_total"]), float(v["seconds"]))
        robust = None
        if "robust" in arrays:
            from refgov.quadrotor.robust import RobustInfo

            robust = RobustInfo.from_dict(json.loads(str(arrays["robust"])))
        return EnvelopeDesign(params, lifting, sets["Z1"], sets["Z"], arrays["box_lower"],
                              arrays["box_upper"], from_cache=True, robust=robust, loop=loop)
    except KeyError as exc:
        raise CacheError(f"{path}: missing array {exc}") from exc
    except ValueError as exc:  # ConfigError from an AdmissibleSet that does not fit together
        raise CacheError(f"{path}: {exc}") from exc


def _from_moas(name: str, loop: ClosedLoop, result: Any, dynamics: np.ndarray,
               exponents: np.ndarray) -> AdmissibleSet:
    poly = result.polyhedron
    return _admissible(name, loop, poly.H, poly.h, np.asarray(dynamics, dtype=float),
                       exponents, int(result.t_star), int(result.rows_total), float(result.seconds))


def compute_envelope_design(
    params: QuadrotorParameters,
    lifting: str | Lifting = "full",
    progress: Callable[[str], None] | None = None,
    disturbance: DisturbanceSpec | None = None,
    loop: ClosedLoop | None = None,
) -> EnvelopeDesign:
    """Compute both sets from scratch (no cache). See the module docstring for the steps; with a
    ``disturbance``, the robust sets of :mod:`refgov.quadrotor.robust`; with a ``loop``
    (:class:`refgov.quadrotor.loop.ClosedLoop`), the sets of that controller's closed loop (None:
    the paper's)."""
    lifting = choose(Lifting, lifting, "lifting").value
    if disturbance is not None and not disturbance.is_none:
        if loop is not None and loop.name != "paper":
            raise ConfigError(f"the robust design is derived for the paper's inner loops, not for "
                              f"[controller] kind = {loop.name!r}: drop the [disturbance] table")
        return _robust_design(params, lifting, progress, disturbance)
    say = progress or (lambda _msg: None)
    described = paper_loop(params) if loop is None else loop
    A_z = described.dynamics
    n = described.n

    # 1. O_inf,Z1 under the linear envelope rows.
    say("O_inf,Z1")
    H1, h1 = described.linear_H, described.linear_h
    set_z1 = maximal_admissible_set(A_z, H1, h1)
    lower, upper = set_z1.polyhedron.coordinate_bounds()
    Z1 = _from_moas("Z1", described, set_z1, A_z, np.eye(n, dtype=int))

    # 2. The lifted system (Eq. 38) and its constraints.
    coeffs, exps = described.thrust_coefficients, described.thrust_exponents
    if lifting == "full":
        basis = monomial_basis(n, 2)
    else:
        seeds = np.vstack([np.eye(n, dtype=int), exps[exps.sum(axis=1) > 0]])
        basis = minimal_basis(A_z, seeds)
    Phi = lifted_dynamics(A_z, basis)
    # Eq. (34) rows, on the band tightened by the design margin (params.thrust_margin).
    H_T, h_T = polynomial_constraint_rows(coeffs, exps, *design_thrust_bounds(params), basis)
    # Angle (and torque) rows of Z1 are linear in z: place them on the degree-1 coordinates.
    H1_lifted = np.zeros((H1.shape[0], basis.size))
    for j in range(n):
        e = np.zeros(n, dtype=int)
        e[j] = 1
        H1_lifted[:, basis.index(tuple(e))] = H1[:, j]
    H_box, h_box, box_lo, box_hi = box_constraint_rows(basis, lower, upper)
    H = np.vstack([H_T, H1_lifted, H_box])
    h = np.concatenate([h_T, h1, h_box])

    say("O_inf,Z")
    set_z = maximal_admissible_set(Phi, H, h)
    Z = _from_moas("Z", described, set_z, Phi, basis.exponents)
    return EnvelopeDesign(params, lifting, Z1, Z, box_lo, box_hi, loop=loop)


def _robust_design(params: QuadrotorParameters, lifting: str,
                   progress: Callable[[str], None] | None,
                   disturbance: DisturbanceSpec) -> EnvelopeDesign:
    from refgov.quadrotor.robust import compute_robust_design
    from refgov.quadrotor.robust_tilt import design_dynamics

    set_z1, set_z, box_lo, box_hi, info = compute_robust_design(params, disturbance, lifting, progress)
    described = paper_loop(params)
    A_z = design_dynamics(params, disturbance) if disturbance.inner_loop == "tilt" else design_system(params)
    Z1 = _from_moas("Z1", described, set_z1, A_z, np.eye(A_z.shape[0], dtype=int))
    Z = _from_moas("Z", described, set_z, set_z.lifted_matrix, set_z.basis.exponents)
    return EnvelopeDesign(params, lifting, Z1, Z, box_lo, box_hi, robust=info)


def design_envelope(
    params: QuadrotorParameters,
    lifting: str | Lifting = "full",
    *,
    cache: CacheSetting = None,
    progress: Callable[[str], None] | None = None,
    disturbance: DisturbanceSpec | None = None,
    loop: ClosedLoop | None = None,
) -> EnvelopeDesign:
    """Both sets, from the disk cache when a valid entry exists, else computed (and cached).

    Parameters
    ----------
    params
        Vehicle, controller and governor parameters.
    lifting
        ``"full"`` (the paper's 44 coordinates) or ``"minimal"`` (the 28 monomials reachable from
        the constraint monomials under the dynamics).
    cache
        Where to read and write the disk cache (:func:`refgov.io.cache.resolve_cache_dir`):
        ``None`` (default) uses ``$REFGOV_CACHE_DIR`` when it is set and no disk cache
        otherwise; ``True`` the per-user folder (:func:`refgov.io.cache.default_cache_dir`, what the
        command line uses); a path that folder; ``False`` recomputes, reading and writing
        nothing.
    progress
        Called with a short label as each set starts.
    disturbance
        What the sets must hold against (:class:`refgov.quadrotor.disturbance.DisturbanceSpec`:
        bounded wind, the rigid body's mismatch); None or an empty one for the nominal design.
    loop
        The controller's closed loop (:class:`refgov.quadrotor.loop.ClosedLoop`, e.g.
        :func:`refgov.quadrotor.px4_cascade.px4_loop`); None: the paper's controller.

    Notes
    -----
    A disk cache that cannot be written is not an error: the sets are returned all the same.
    """
    lifting = choose(Lifting, lifting, "lifting").value
    if disturbance is not None and disturbance.is_none:
        disturbance = None
    from refgov.quadrotor.validity import warn_model_validity

    if loop is None:  # the paper's loop (the PX4 cascade's loops are checked by px4_loop)
        warn_model_validity(params)  # limits past the small-angle model, Ts long for the loop
    if loop is not None and loop.name == "paper":
        loop = None  # the paper's loop: the same sets, cache entries and files as without it
    key = design_cache_key(params, lifting, disturbance, loop)
    folder = resolve_cache_dir(cache)
    path = None if folder is None else folder / f"envelope-{key}.npz"
    design = None
    if path is not None and path.exists():
        try:
            design = _load_cached(path, key, params, lifting, loop)
            if (design.disturbance is None) != (disturbance is None):
                raise CacheError(f"{path} holds another kind of design")
        except CacheError:
            design = None  # corrupt or stale: recompute below and overwrite
    if design is None:
        with one_blas_thread():  # small matrices: a second BLAS thread only waits (base.threads)
            if loop is None:
                design = compute_envelope_design(params, lifting, progress, disturbance)
            else:
                design = compute_envelope_design(params, lifting, progress, disturbance, loop=loop)
        if path is not None:  # an unwritable cache is not an error: the sets are still correct
            write_entry(path, key, _cache_arrays(design))
    return design
