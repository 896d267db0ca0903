"""Open paths held at their ends: :class:`MinimumSnapPath` through waypoints, :class:`SplinePath` through samples.

Both hold their first point before their start and their last after their end, with every
derivative zero there. :class:`MinimumSnapPath` is the piecewise polynomial of least integrated
squared snap through the waypoints at given (or speed-derived, :func:`speed_durations`) times,
at rest at both ends; :class:`SplinePath` is a quintic spline through (or near) sampled
positions. The waypoint and time checks (:func:`as_waypoints`, :func:`as_waypoint_times`) are
shared with the config reader.

Both take planar points ``[x, y]`` or spatial ones ``[x, y, z]`` (every point the same): a
spatial path is the same polynomial or spline with a third axis, solved together with the other
two; its ``flat(t)`` is the planar part and ``vertical(t)`` the altitude
(:class:`~refgov.quadrotor.flat_output.VerticalOutput`), and its ``dimension`` is 3.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from fractions import Fraction
from typing import ClassVar

import numpy as np
import scipy.interpolate
import scipy.linalg

from refgov.base.constants import MIN_SNAP_RCOND, MIN_SNAP_RESIDUAL_TOL, WAYPOINT_SEPARATION_TOL
from refgov.base.errors import ConfigError
from refgov.quadrotor.flat_output import FlatOutput, _finite, _SpatialPath, segment_lengths

__all__ = [
    "MinimumSnapPath",
    "SplinePath",
    "as_waypoints",
    "as_waypoint_times",
    "speed_durations",
]


# ---------------------------------------------------------------------- open paths: shared
def _hold_outside(
    t: np.ndarray, t_first: float, t_last: float, first: np.ndarray, last: np.ndarray,
    values: list[np.ndarray],
) -> FlatOutput:
    """Replace the samples before ``t_first`` (after or at ``t_last``) by the held end point.

    ``values`` holds the five derivatives (order 0..4) of the path at the flattened ``t``, each of
    shape ``(n, d)``; outside ``[t_first, t_last)`` the position is ``first`` (``last``) and every
    derivative 0. Returns them reshaped to ``t.shape + (d,)``.
    """
    flat_t = t.reshape(-1)
    before = flat_t < t_first
    after = flat_t >= t_last
    out = []
    for k, arr in enumerate(values):
        arr = np.array(arr, dtype=float)
        arr[before] = first if k == 0 else 0.0
        arr[after] = last if k == 0 else 0.0
        out.append(arr.reshape(t.shape + (arr.shape[-1],)))
    return FlatOutput(*out)


def as_waypoints(value: object, name: str = "points") -> np.ndarray:
    """Check a list of waypoints and return it as a read-only ``(n, 2)`` or ``(n, 3)`` array, m.

    Every point is ``[x, y]`` (a planar path) or every one ``[x, y, z]`` (a spatial one).

    Raises
    ------
    ConfigError
        Unless ``value`` is a list of at least two ``[x, y]`` pairs, or of at least two
        ``[x, y, z]`` triples, of finite numbers (one sentence naming the first point whose length
        differs from the first point's), with no two consecutive points closer than
        :data:`refgov.base.constants.WAYPOINT_SEPARATION_TOL`.
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)):
        raise ConfigError(f"'{name}' must be a list of [x, y] (or [x, y, z]) points, got {value!r}.")
    rows = []
    width = None
    for i, p in enumerate(value):
        if isinstance(p, (str, bytes)) or not isinstance(p, (list, tuple, np.ndarray)) or len(p) not in (2, 3):
            raise ConfigError(f"'{name}[{i}]' must be a point [x, y] or [x, y, z] of numbers, got {p!r}.")
        if width is None:
            width = len(p)
        elif len(p) != width:
            raise ConfigError(f"'{name}[{i}]' = {list(p)!r} has {len(p)} coordinates but '{name}[0]' has "
                              f"{width}: give every point as [x, y] or every one as [x, y, z].")
        rows.append(tuple(_finite(f"{name}[{i}][{a}]", p[a]) for a in range(width)))
    if len(rows) < 2:
        raise ConfigError(f"'{name}' must hold at least 2 points, got {len(rows)}.")
    pts = np.array(rows, dtype=float)
    gaps = segment_lengths(pts)
    repeated = np.flatnonzero(gaps <= WAYPOINT_SEPARATION_TOL)
    if repeated.size:
        i = int(repeated[0])
        raise ConfigError(f"'{name}[{i + 1}]' repeats the point before it, {rows[i]!r}; "
                          "consecutive waypoints must differ.")
    pts.setflags(write=False)
    return pts


def as_waypoint_times(value: object, n: int, name: str = "times") -> np.ndarray:
    """Check the times at which ``n`` waypoints are reached; return a read-only ``(n,)`` array, s.

    Raises
    ------
    ConfigError
        Unless ``value`` holds ``n`` finite numbers, strictly increasing, the first >= 0.
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)):
        raise ConfigError(f"'{name}' must be a list of times in s, got {value!r}.")
    times = np.array([_finite(f"{name}[{i}]", x) for i, x in enumerate(value)], dtype=float)
    if times.shape != (n,):
        raise ConfigError(f"'{name}' must hold one time per waypoint ({n}), got {times.size}.")
    if times[0] < 0.0:
        raise ConfigError(f"'{name}[0]' must be >= 0 s (the flight starts at t = 0), got {times[0]:.6g}.")
    bad = np.flatnonzero(np.diff(times) <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ConfigError(f"'{name}' must increase strictly, but {name}[{i}] = {times[i]:.6g} s "
                          f"follows {times[i - 1]:.6g} s.")
    times.setflags(write=False)
    return times


#: A segment that starts or ends at rest is flown in this many times ``length / speed``
#: (see :func:`speed_durations`).
REST_SEGMENT_FACTOR: float = 2.0


def speed_durations(points: np.ndarray, speed: float) -> np.ndarray:
    """Segment durations for a cruise ``speed`` (m/s): ``length / speed``, longer at the ends.

    A segment between two interior waypoints takes ``L_i / speed``. The first and the last
    segment start or end at rest; at a constant acceleration from rest the mean speed over a
    segment is half the final one, so they take :data:`REST_SEGMENT_FACTOR` ``L_i / speed``
    (a single segment, at rest at both ends, too). The minimum-snap polynomial is not a
    constant-speed profile: ``speed`` sets the timing, it is not a bound on the path's speed.

    Parameters
    ----------
    points : ndarray, shape (n, 2) or (n, 3)
        Waypoints, m (as :func:`as_waypoints` returns them).
    speed : float
        m/s, positive.

    Returns
    -------
    ndarray, shape (n - 1,)
        s.
    """
    speed = _finite("speed", speed)
    if speed <= 0.0:
        raise ConfigError(f"'speed' must be positive, got {speed!r} m/s.")
    durations = segment_lengths(points) / speed
    durations[0] *= REST_SEGMENT_FACTOR
    if durations.size > 1:
        durations[-1] *= REST_SEGMENT_FACTOR
    return durations


# ---------------------------------------------------------------------- minimum snap
def _derivative_row(order: int, tau: float, degree: int) -> np.ndarray:
    """``d^k/dtau^k`` of ``[1, tau, ..., tau^degree]`` at ``tau``: ``j! / (j - k)! tau^(j - k)``."""
    row = np.zeros(degree + 1)
    for j in range(order, degree + 1):
        row[j] = math.perm(j, order) * tau ** (j - order)
    return row


def _snap_gram_exact(degree: int) -> list[list[Fraction]]:
    """``Q0[j][l] = int_0^1 (d^4 tau^j / dtau^4)(d^4 tau^l / dtau^4) dtau``, exactly."""
    return [[Fraction(math.perm(j, 4) * math.perm(l, 4), j + l - 7) if j >= 4 and l >= 4 else Fraction(0)
             for l in range(degree + 1)] for j in range(degree + 1)]


def _snap_gram(degree: int) -> np.ndarray:
    """:func:`_snap_gram_exact` as floats."""
    return np.array(_snap_gram_exact(degree), dtype=float)


def _inverse_exact(rows: list[list[Fraction]]) -> list[list[Fraction]]:
    """Inverse of a nonsingular rational matrix by Gauss-Jordan elimination, exactly."""
    n = len(rows)
    aug = [list(row) + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(rows)]
    for col in range(n):
        pivot = next(r for r in range(col, n) if aug[r][col] != 0)
        aug[col], aug[pivot] = aug[pivot], aug[col]
        inv_p = 1 / aug[col][col]
        aug[col] = [x * inv_p for x in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0:
                f = aug[r][col]
                aug[r] = [x - f * y for x, y in zip(aug[r], aug[col])]
    return [row[n:] for row in aug]


@functools.lru_cache(maxsize=None)
def _hermite_exact() -> tuple[tuple[Fraction, ...], ...]:
    """``E^-1`` for degree 9: coefficients of ``tau^j`` from ``[p^(k)(0)]_(k<5) ++ [p^(k)(1)]_(k<5)``."""
    E = [[Fraction(math.perm(j, k)) if j == k else Fraction(0) for j in range(10)] for k in range(5)]
    E += [[Fraction(math.perm(j, k)) if j >= k else Fraction(0) for j in range(10)] for k in range(5)]
    return tuple(tuple(row) for row in _inverse_exact(E))


def _hermite_inverse() -> np.ndarray:
    """:func:`_hermite_exact` as floats, shape (10, 10)."""
    return np.array(_hermite_exact(), dtype=float)


@functools.lru_cache(maxsize=None)
def _hermite_snap_gram_exact() -> tuple[tuple[Fraction, ...], ...]:
    """``G = E^-T Q0 E^-1``: the snap integral over [0, 1] as a quadratic form in end derivatives."""
    Ei, Q = _hermite_exact(), _snap_gram_exact(9)
    QE = [[sum(Q[a][b] * Ei[b][c] for b in range(10)) for c in range(10)] for a in range(10)]
    return tuple(tuple(sum(Ei[a][r] * QE[a][c] for a in range(10)) for c in range(10)) for r in range(10))


def _hermite_snap_gram() -> np.ndarray:
    """:func:`_hermite_snap_gram_exact` as floats, shape (10, 10)."""
    return np.array(_hermite_snap_gram_exact(), dtype=float)


@dataclasses.dataclass(frozen=True, eq=False)
class MinimumSnapPath(_SpatialPath):
    """Minimum-snap piecewise polynomial through waypoints, at rest at both ends.

    Between the waypoints ``P_0 .. P_M``, reached at ``t_0 < ... < t_M``, each axis is a
    polynomial of degree :attr:`degree` = 9 per segment, in the segment's own time
    ``tau = (t - t_i) / T_i`` in [0, 1] (``T_i = t_(i+1) - t_i``). The coefficients minimise the
    snap integral of both axes, ``J = sum_i int_(t_i)^(t_(i+1)) |d^4 p / dt^4|^2 dt``, subject to

    * ``p(t_i) = P_i`` at every waypoint (both ends of each segment);
    * continuity of the 1st to 4th derivatives at the interior waypoints;
    * rest at both ends: the 1st to 4th derivatives are 0 at ``t_0`` and ``t_M``.

    Before ``t_0`` the path holds ``P_0`` and after ``t_M`` it holds ``P_M`` (every derivative 0),
    so the whole path is four times continuously differentiable and the feedforward of
    Eqs. (22), (30) is continuous.

    **Why degree 9 and not the classic 7.** Rest through the snap at both ends is 10 conditions on
    a path of one segment; a degree-7 polynomial has 8 coefficients, so it cannot meet them. With
    degree 9 every number of segments is feasible, and the solution is unique: two minimisers
    differ by a piecewise cubic (zero snap) with continuous 0th to 3rd derivatives, that is one
    cubic, with zero 1st to 3rd derivatives at an end and zero value at the waypoints: zero.

    **Solve** (the standard unconstrained reformulation, closed form). A degree-9 segment is
    fixed by its 0th to 4th derivatives at both ends (Hermite interpolation, 10 conditions for 10
    coefficients; the inverse ``E^-1`` of that map is computed once in exact rational arithmetic).
    Sharing these end derivatives between neighbouring segments makes continuity hold by
    construction; the positions and the rest conditions fix some of them, and the 1st to 4th
    derivatives at the interior waypoints are free. The snap integral is a quadratic form in the
    end derivatives (``T_i^-7 w_i^T G w_i`` with ``G = E^-T Q0 E^-1`` exact), so the optimum is the
    solution of one symmetric positive definite system ``R u = -r`` in the free derivatives (the
    axes, two or three, as as many right-hand sides: the cost is a sum over the axes, so a
    spatial path's ``x`` and ``y`` are those of the planar path through the same ``x, y``). Because every feasible piecewise polynomial has exactly one
    set of end derivatives, this is the minimum over all of them. Conditioning: each segment is
    written in its own time ``tau`` in [0, 1], each free derivative of order ``k`` is scaled by
    the geometric mean of its two segment durations to the power ``k`` (so every unknown is in
    m), the cost is scaled by the mean duration to the 7th power, and ``R`` is Jacobi-scaled. A
    reciprocal condition number of the scaled ``R`` below
    :data:`refgov.base.constants.MIN_SNAP_RCOND`, or constraints missed by more than
    :data:`refgov.base.constants.MIN_SNAP_RESIDUAL_TOL` times the path's size after the solve (the
    check evaluates the coefficients at both ends of every segment), means durations too uneven
    for the representation and raises :class:`~refgov.base.errors.ConfigError`.

    Parameters
    ----------
    points : array_like, shape (M + 1, 2) or (M + 1, 3)
        Waypoints ``[x, y]`` or ``[x, y, z]``, m; at least 2, no two consecutive ones equal.
    times : array_like, shape (M + 1,)
        When each waypoint is reached, s: strictly increasing, the first >= 0 (the drone waits at
        ``P_0`` until ``times[0]``).

    See Also
    --------
    from_speed : the times from a cruise speed.
    """

    points: np.ndarray
    times: np.ndarray
    _coefficients: np.ndarray = dataclasses.field(init=False, repr=False)
    _derivative_coefficients: tuple[np.ndarray, ...] = dataclasses.field(init=False, repr=False)

    #: Degree of each segment's polynomial.
    degree: ClassVar[int] = 9

    def __post_init__(self) -> None:
        points = as_waypoints(self.points, "points")
        times = as_waypoint_times(self.times, points.shape[0], "times")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "_columns", points.shape[1])
        coef = self._solve()
        coef.setflags(write=False)
        object.__setattr__(self, "_coefficients", coef)
        # d^k p / dt^k = T_i^-k sum_j c_(j+k) (j+k)!/j! tau^j: one coefficient array per order.
        T = self.durations
        derivs = []
        for k in range(5):
            factors = np.array([math.perm(j + k, k) for j in range(self.degree + 1 - k)], dtype=float)
            dk = coef[:, k:, :] * factors[None, :, None] / (T[:, None, None] ** k)
            dk.setflags(write=False)
            derivs.append(dk)
        object.__setattr__(self, "_derivative_coefficients", tuple(derivs))

    @classmethod
    def from_speed(cls, points: object, speed: float, start_time: float = 0.0) -> MinimumSnapPath:
        """The path through ``points`` timed by a cruise ``speed`` (m/s), see :func:`speed_durations`.

        ``start_time`` (s, >= 0) is when the drone leaves the first point.
        """
        pts = as_waypoints(points, "points")
        start = _finite("start_time", start_time)
        durations = speed_durations(pts, speed)
        return cls(pts, start + np.concatenate([[0.0], np.cumsum(durations)]))

    @property
    def durations(self) -> np.ndarray:
        """Segment durations ``T_i``, s, shape (M,)."""
        return np.diff(self.times)

    @property
    def end_time(self) -> float:
        """``t_M``, when the path reaches its last point and stops, s."""
        return float(self.times[-1])

    @property
    def coefficients(self) -> np.ndarray:
        """Coefficients ``c[i, j, axis]`` of ``tau^j`` in segment ``i`` (``tau`` in [0, 1]), m."""
        return self._coefficients

    def _solve(self) -> np.ndarray:
        M = self.points.shape[0] - 1
        T = np.diff(self.times)
        E_inv, G = _hermite_inverse(), _hermite_snap_gram()
        # Local time scale of each waypoint (the free derivatives are solved for as
        # tau_j^k p^(k)(t_j), in m): the geometric mean of the adjacent durations.
        scale = np.ones(M + 1)
        scale[1:M] = np.sqrt(T[:-1] * T[1:])
        n_free = 4 * (M - 1)
        weight = (float(np.mean(T)) / T) ** 7  # segment i's cost is T_i^-7 w_i^T G w_i
        R = np.zeros((n_free, n_free))
        d_axes = self.points.shape[1]
        r = np.zeros((n_free, d_axes))
        fixed, free = [], []
        for i in range(M):
            # w_i = [T_i^k p^(k)(t_i)]_(k=0..4) ++ [T_i^k p^(k)(t_(i+1))]_(k=0..4) = F_i + B_i u,
            # B_i with one entry (T_i / scale_j)^k per free derivative k of waypoint j = i, i+1.
            F = np.zeros((10, d_axes))
            F[0], F[5] = self.points[i], self.points[i + 1]
            local, cols, factor = [], [], []
            for end, j in ((0, i), (5, i + 1)):
                if 1 <= j <= M - 1:  # an interior waypoint: its derivatives 1..4 are free
                    for k in range(1, 5):
                        local.append(end + k)
                        cols.append(4 * (j - 1) + k - 1)
                        factor.append((T[i] / scale[j]) ** k)
            f = np.array(factor)
            GB = G[:, local] * f[None, :]  # G B_i restricted to its nonzero columns
            R[np.ix_(cols, cols)] += weight[i] * f[:, None] * GB[local, :]
            r[cols] += weight[i] * GB.T @ F
            fixed.append(F)
            free.append((local, cols, f))
        u = np.zeros((n_free, d_axes))
        if n_free:
            d = 1.0 / np.sqrt(np.diag(R))  # Jacobi scaling before the conditioning check
            R_scaled = R * d[:, None] * d[None, :]
            eig = np.linalg.eigvalsh(R_scaled)
            rcond = float(eig[0] / eig[-1]) if eig[-1] > 0.0 else 0.0
            if not rcond >= MIN_SNAP_RCOND:
                raise ConfigError(
                    f"The waypoint timing gives segment durations from {T.min():.3g} to "
                    f"{T.max():.3g} s, too uneven for a well-conditioned minimum-snap solve "
                    f"(reciprocal condition number {rcond:.2g}); space the waypoints or their "
                    "times more evenly."
                )
            u = -d[:, None] * scipy.linalg.solve(R_scaled, d[:, None] * r, assume_a="pos")
        coef = np.empty((M, 10, d_axes))
        for i, (F, (local, cols, f)) in enumerate(zip(fixed, free)):
            w = F.copy()
            w[local] += f[:, None] * u[cols]
            coef[i] = E_inv @ w

        self._check_constraints(coef, T)
        return coef

    def _check_constraints(self, coef: np.ndarray, T: np.ndarray) -> None:
        """Raise ConfigError unless ``coef`` meets the waypoint, continuity and rest conditions."""
        deg = self.degree

        def at(i: int, k: int, tau: float) -> np.ndarray:  # k-th time derivative, m/s^k
            return _derivative_row(k, tau, deg) @ coef[i] / T[i] ** k

        M = T.size
        errors = [at(i, 0, 0.0) - self.points[i] for i in range(M)]
        errors += [at(i, 0, 1.0) - self.points[i + 1] for i in range(M)]
        for k in range(1, 5):
            scale = np.min(T) ** k  # compare derivatives in m (times a time scale^k)
            errors += [scale * at(0, k, 0.0), scale * at(M - 1, k, 1.0)]
            errors += [scale * (at(i - 1, k, 1.0) - at(i, k, 0.0)) for i in range(1, M)]
        size = max(1.0, float(np.max(np.abs(self.points))))
        worst = float(np.max(np.abs(errors)))
        if not worst <= MIN_SNAP_RESIDUAL_TOL * size:
            raise ConfigError(
                f"The minimum-snap path misses its waypoint or continuity conditions by {worst:.3g} m "
                f"in floating point: segment durations from {T.min():.3g} to {T.max():.3g} s are "
                "too uneven; space the waypoints or their times more evenly."
            )

    def snap_integral(self) -> float:
        """``J = int_(t_0)^(t_M) |d^4 p / dt^4|^2 dt`` (every axis), m^2/s^7, exactly."""
        Q0 = _snap_gram(self.degree)
        T = self.durations
        return float(sum(
            np.einsum("ja,jl,la->", self._coefficients[i], Q0, self._coefficients[i]) / T[i] ** 7
            for i in range(T.size)
        ))

    def _full(self, t: np.ndarray) -> FlatOutput:
        """Every axis (2 or 3) at ``t`` (s)."""
        tf = t.reshape(-1)
        M = self.durations.size
        seg = np.clip(np.searchsorted(self.times, tf, side="right") - 1, 0, M - 1)
        tau = (tf - self.times[seg]) / self.durations[seg]
        values = []
        for dk in self._derivative_coefficients:
            C = dk[seg]  # (n, terms, axes)
            acc = C[:, -1, :].copy()
            for j in range(C.shape[1] - 2, -1, -1):  # Horner in tau
                acc = acc * tau[:, None] + C[:, j, :]
            values.append(acc)
        return _hold_outside(t, float(self.times[0]), self.end_time, self.points[0],
                             self.points[-1], values)


# ---------------------------------------------------------------------- splines through samples
@dataclasses.dataclass(frozen=True, eq=False)
class SplinePath(_SpatialPath):
    """A spline of degree 5 through (or near) samples ``(t_i, x_i, y_i)`` (or ``(t_i, x_i, y_i, z_i)``), held at its ends.

    With ``smoothing = 0`` each axis is the interpolating quintic spline of
    :func:`scipy.interpolate.make_interp_spline` (``k = 5``, not-a-knot end conditions); with
    ``smoothing > 0`` it is FITPACK's smoothing spline (:func:`scipy.interpolate.splrep`, the
    routine behind ``UnivariateSpline``, ``k = 5``): the spline with the fewest knots whose sum of
    squared residuals on that axis is at most ``smoothing`` (m^2). A quintic spline with simple
    knots is four times continuously differentiable, so ``d4`` exists and is continuous; the
    derivatives are the spline's own (exact).

    Before the first sample the path holds the spline's value there, every derivative 0. After
    the last it is held as ``hold`` says:

    - ``"rest"``: the value at the last time, every derivative 0. **The path should then end at
      rest**: if the samples still move at the last time, the velocity (and higher derivatives)
      jump to 0 there and the nominal reference jumps with them (the governor keeps the
      envelope, the drone brakes hard).
    - ``"last"``: on at the last velocity, in a straight line (acceleration and higher 0).
    - ``"auto"`` (the default): ``"rest"``, and a flight past the end of a path that still moves
      there gets a one-line warning naming the time of the step (:meth:`overrun_warning`).

    A path that starts moving at its first time makes a jump there likewise.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s; finite and strictly increasing; ``n >= 6`` (degree + 1).
    xy : array_like, shape (n, 2) or (n, 3)
        Sample positions ``[x, y]`` (or ``[x, y, z]``: a spatial path), m; finite.
    smoothing : float
        FITPACK's ``s`` per axis, m^2 (>= 0; 0 interpolates).
    hold : {"auto", "rest", "last"}
        What the path does after its last sample (above).
    """

    t: np.ndarray
    xy: np.ndarray
    smoothing: float = 0.0
    hold: str = "auto"
    _splines: tuple[scipy.interpolate.BSpline, ...] = dataclasses.field(init=False, repr=False)

    #: Degree of the spline.
    degree: ClassVar[int] = 5
    #: The ways to hold the end (``hold``).
    HOLDS: ClassVar[tuple[str, ...]] = ("auto", "rest", "last")
    #: A path whose end speed is below this is at rest there, m/s (the warning's threshold).
    REST_SPEED_MPS: ClassVar[float] = 1e-3

    def __post_init__(self) -> None:
        try:
            t = np.array(self.t, dtype=float)
            xy = np.array(self.xy, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError("Spline samples 't' and 'xy' must be arrays of numbers.") from None
        k = self.degree
        if t.ndim != 1 or xy.ndim != 2 or xy.shape[0] != t.size or xy.shape[1] not in (2, 3):
            raise ConfigError(f"Spline samples need t of shape (n,) and xy of shape (n, 2) or (n, 3), got "
                              f"{t.shape} and {xy.shape}.")
        if t.size < k + 1:
            raise ConfigError(f"A degree-{k} spline needs at least {k + 1} samples, got {t.size}.")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
            raise ConfigError("Spline samples must be finite.")
        if np.any(np.diff(t) <= 0.0):
            raise ConfigError("Spline sample times must increase strictly.")
        if not isinstance(self.hold, str) or self.hold not in self.HOLDS:
            raise ConfigError(f"Trajectory parameter 'hold' must be one of "
                              f"{', '.join(repr(h) for h in self.HOLDS)}, got {self.hold!r}.")
        smoothing = _finite("smoothing", self.smoothing)
        if smoothing < 0.0:
            raise ConfigError(f"Trajectory parameter 'smoothing' must be >= 0, got {smoothing!r}.")
        t.setflags(write=False)
        xy.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "smoothing", smoothing)
        object.__setattr__(self, "_columns", xy.shape[1])
        if smoothing == 0.0:
            spl = scipy.interpolate.make_interp_spline(t, xy, k=k)
            splines = tuple(scipy.interpolate.BSpline(spl.t, spl.c[:, a], k) for a in range(xy.shape[1]))
        else:
            fits = []
            for a in range(xy.shape[1]):
                tck, _, ier, msg = scipy.interpolate.splrep(t, xy[:, a], k=k, s=smoothing, full_output=True)
                if ier > 0:  # FITPACK gave up (smoothing too small for the data); never used as is
                    raise ConfigError(f"The smoothing spline failed on axis {'xyz'[a]} (FITPACK: "
                                      f"{' '.join(str(msg).split())}); raise 'smoothing'.")
                fits.append(scipy.interpolate.BSpline(*tck))
            splines = tuple(fits)
        object.__setattr__(self, "_splines", splines)

    @property
    def end_time(self) -> float:
        """Time of the last sample, s."""
        return float(self.t[-1])

    def _full(self, t: np.ndarray) -> FlatOutput:
        """Every axis (2 or 3) at ``t`` (s)."""
        tf = np.clip(t.reshape(-1), self.t[0], self.t[-1])
        values = [np.stack([spl(tf, nu=k) for spl in self._splines], axis=-1) for k in range(5)]
        first = np.array([spl(self.t[0]) for spl in self._splines], dtype=float)
        last = np.array([spl(self.t[-1]) for spl in self._splines], dtype=float)
        out = _hold_outside(t, float(self.t[0]), self.end_time, first, last, values)
        if self.hold != "last":
            return out
        # on at the last velocity: p(t) = p_end + v_end (t - t_end), the rest 0 (already)
        v_end = self.end_velocity()
        after = (t >= self.end_time)[..., None]
        dt = (t - self.end_time)[..., None]
        return FlatOutput(np.where(after, last + v_end * dt, out.pos),
                          np.where(after, v_end, out.d1), out.d2, out.d3, out.d4)

    def end_velocity(self) -> np.ndarray:
        """The path's velocity at its last sample, m/s, shape (2,) (or (3,) for a spatial path)."""
        return np.array([spl(self.t[-1], nu=1) for spl in self._splines], dtype=float)

    def overrun_warning(self, last_time: float) -> str | None:
        """The one line a flight whose last sample is at ``last_time`` s deserves, or None.

        Only with ``hold = "auto"``, a flight that reaches the path's last time and a path that
        still moves there (speed above :data:`REST_SPEED_MPS`): the reference steps to rest at
        the last time.
        """
        speed = float(np.linalg.norm(self.end_velocity()))
        if self.hold != "auto" or last_time < self.end_time or speed <= self.REST_SPEED_MPS:
            return None
        return (f"the samples path still moves at its end ({speed:.3g} m/s at t = {self.end_time:g} s) "
                f"and the flight goes on to t = {last_time:g} s: its reference steps to rest at "
                f"t = {self.end_time:g} s; choose hold = \"rest\" (stop there) or \"last\" (fly on "
                f"at that velocity) in [trajectory]")
