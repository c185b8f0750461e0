"""Sphere worlds (Section 2.2 of the paper), batch-first.

A sphere world is the workspace ball ``{x : ||x|| < rho0}`` of ``R^n`` punctured by ``m >= 0`` spherical
obstacles, together with the robot's target sphere ``B_T`` (center ``x_T``, radius ``r_T``).  Obstacle and
target centers may carry leading batch axes, so one :class:`SphereWorld` holds ``B`` worlds that share the
workspace radius, the obstacle radii and the target radius.

Validity (Section 2.2 and Assumption 2): every closure lies inside the workspace, no two closures intersect
and every pair of boundaries is at least ``separation`` (``delta + sqrt(eps)`` in the paper) apart.  A
violation raises :class:`InvalidWorldError` naming the pair and the shortfall.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["InvalidWorldError", "SphereWorld", "pairwise_gaps"]

FloatArray = NDArray[np.float64]


class InvalidWorldError(ValueError):
    """A sphere world violates validity (Section 2.2 / Assumption 2) or is malformed."""


def _as_finite_float(name: str, value: ArrayLike) -> float:
    """A scalar field as a float: a finite Python number at once, anything else through
    :func:`_as_float_array` (its errors)."""
    if (type(value) is float or type(value) is int) and math.isfinite(value):
        return float(value)
    return float(_as_float_array(name, value))


def _as_float_array(name: str, value: ArrayLike) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidWorldError(f"{name} must be numeric, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise InvalidWorldError(f"{name} contains NaN or inf: {arr!r}; pass finite numbers")
    return arr


def pairwise_gaps(
    rho0: float,
    obstacle_centers: FloatArray,
    obstacle_radii: FloatArray,
    target_center: FloatArray,
    target_radius: float,
) -> tuple[FloatArray, list[str]]:
    """Boundary-to-boundary gaps of every pair of spheres, batch-first.

    Returns ``(gaps, names)`` where ``gaps`` has shape ``batch + (P,)`` and ``names[p]`` says which pair
    column ``p`` measures ("obstacle 0 / boundary", "obstacle 0 / obstacle 1", "target / boundary", ...).
    A negative gap means the two closures intersect (or a sphere sticks out of the workspace).
    """
    m = obstacle_radii.shape[0]
    batch = np.broadcast_shapes(obstacle_centers.shape[:-2], target_center.shape[:-1])
    n = target_center.shape[-1]
    obstacle_centers = np.broadcast_to(obstacle_centers, batch + obstacle_centers.shape[-2:])
    target_center = np.broadcast_to(target_center, batch + (n,))
    t_norm = np.linalg.norm(target_center, axis=-1)
    gaps = np.empty(batch + (1 + 2 * m + m * (m - 1) // 2,))
    gaps[..., 0] = rho0 - target_radius - t_norm
    if m:
        o_norm = np.linalg.norm(obstacle_centers, axis=-1)  # batch + (m,)
        to_t = np.linalg.norm(obstacle_centers - target_center[..., None, :], axis=-1)
        gaps[..., 1 : 1 + 2 * m : 2] = rho0 - obstacle_radii - o_norm
        gaps[..., 2 : 2 + 2 * m : 2] = to_t - obstacle_radii - target_radius
        i, j = _pairs(m)
        d = np.linalg.norm(obstacle_centers[..., i, :] - obstacle_centers[..., j, :], axis=-1)
        gaps[..., 1 + 2 * m :] = d - obstacle_radii[i] - obstacle_radii[j]
    return gaps, list(_pair_names(m))


@functools.cache
def _pairs(m: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The obstacle pairs ``i < j`` in row-major order (:func:`pairwise_gaps`' columns after the first
    ``1 + 2m``)."""
    i, j = np.triu_indices(m, 1)
    return i, j


@functools.cache
def _pair_names(m: int) -> tuple[str, ...]:
    """What each column of :func:`pairwise_gaps` measures, for ``m`` obstacles."""
    names = ["target / boundary"]
    for j in range(m):
        names += [f"obstacle {j} / boundary", f"obstacle {j} / target"]
    names += [f"obstacle {i} / obstacle {j}" for i, j in zip(*_pairs(m), strict=True)]
    return tuple(names)


@dataclass(frozen=True, eq=False)
class SphereWorld:
    """A (batch of) valid sphere world(s).

    Parameters
    ----------
    rho0:
        Workspace radius; the workspace is the open ball of radius ``rho0`` at the origin.
    obstacle_centers:
        Array of shape ``batch + (m, n)``; ``m`` may be 0 (pass ``np.zeros((0, n))``).
    obstacle_radii:
        Array of shape ``(m,)``, shared by the batch; each radius > 0.
    target_center:
        Array of shape ``batch + (n,)``.
    target_radius:
        ``r_T > 0``: the robot's destination is the target sphere's surface.
    separation:
        Minimum boundary-to-boundary gap demanded between every pair of spheres (the paper's
        ``delta + sqrt(eps)`` of Assumption 2). ``0`` demands only that closures are disjoint.
    validate:
        Check validity on construction (default). The simulator passes ``False`` for states it keeps
        valid by construction.

    Examples
    --------
    >>> import numpy as np
    >>> w = SphereWorld(1.0, [[0.5, 0.0]], [0.2], [0.0, 0.5], 0.1)
    >>> w.n, w.m, w.batch_shape
    (2, 1, ())
    """

    rho0: float
    obstacle_centers: FloatArray
    obstacle_radii: FloatArray
    target_center: FloatArray
    target_radius: float
    separation: float = 0.0
    validate: bool = True

    def __post_init__(self) -> None:
        rho0 = _as_finite_float("rho0", self.rho0)
        if not rho0 > 0:
            raise InvalidWorldError(f"rho0 (workspace radius) must be > 0, got {rho0}")
        r_t = _as_finite_float("target_radius", self.target_radius)
        if not r_t > 0:
            raise InvalidWorldError(f"target_radius must be > 0, got {r_t}")
        sep = _as_finite_float("separation", self.separation)
        if sep < 0:
            raise InvalidWorldError(f"separation must be >= 0, got {sep}")
        tc = _as_float_array("target_center", self.target_center)
        if tc.ndim < 1 or tc.shape[-1] not in (2, 3):
            raise InvalidWorldError(
                f"target_center must have shape batch + (n,) with n = 2 or 3, got shape {tc.shape}"
            )
        n = tc.shape[-1]
        radii = _as_float_array("obstacle_radii", self.obstacle_radii)
        if radii.ndim != 1:
            raise InvalidWorldError(f"obstacle_radii must have shape (m,), got shape {radii.shape}")
        m = radii.shape[0]
        oc = _as_float_array("obstacle_centers", self.obstacle_centers)
        if m == 0 and oc.size == 0:
            oc = np.zeros(tc.shape[:-1] + (0, n))
        if oc.ndim < 2 or oc.shape[-2:] != (m, n):
            raise InvalidWorldError(
                f"obstacle_centers must have shape batch + (m, n) = batch + ({m}, {n}) to match "
                f"obstacle_radii {radii.shape} and target_center {tc.shape}; got shape {oc.shape}"
            )
        if np.any(radii <= 0):
            j = int(np.argmax(radii <= 0))
            raise InvalidWorldError(f"obstacle {j} has radius {radii[j]}; radii must be > 0")
        try:
            np.broadcast_shapes(oc.shape[:-2], tc.shape[:-1])
        except ValueError as exc:
            raise InvalidWorldError(
                f"batch shapes of obstacle_centers {oc.shape[:-2]} and target_center {tc.shape[:-1]} "
                "do not broadcast"
            ) from exc
        object.__setattr__(self, "rho0", rho0)
        object.__setattr__(self, "target_radius", r_t)
        object.__setattr__(self, "separation", sep)
        object.__setattr__(self, "target_center", tc)
        object.__setattr__(self, "obstacle_radii", radii)
        object.__setattr__(self, "obstacle_centers", oc)
        if self.validate:
            self.check()

    # ------------------------------------------------------------------ shape
    @property
    def n(self) -> int:
        """Dimension of the ambient space."""
        return int(self.target_center.shape[-1])

    @property
    def m(self) -> int:
        """Number of interior obstacles."""
        return int(self.obstacle_radii.shape[0])

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading batch axes shared by the obstacle and target centers."""
        return tuple(np.broadcast_shapes(self.obstacle_centers.shape[:-2], self.target_center.shape[:-1]))

    # --------------------------------------------------------------- validity
    def gaps(self) -> tuple[FloatArray, list[str]]:
        """Boundary gaps of every pair of spheres; see :func:`pairwise_gaps`."""
        return pairwise_gaps(
            self.rho0, self.obstacle_centers, self.obstacle_radii, self.target_center, self.target_radius
        )

    def min_gap(self) -> FloatArray:
        """Smallest boundary-to-boundary gap per world (shape ``batch_shape``)."""
        g, _ = self.gaps()
        return g.min(axis=-1)

    def is_valid(self) -> NDArray[np.bool_]:
        """Per-world validity mask (shape ``batch_shape``)."""
        g, _ = self.gaps()
        return np.all((g > 0) & (g >= self.separation), axis=-1)

    def check(self) -> None:
        """Raise :class:`InvalidWorldError` naming the first offending pair and its shortfall."""
        g, names = self.gaps()
        need = self.separation
        bad = (g <= 0) | (g < need)
        if not np.any(bad):
            return
        flat_g = g.reshape(-1, g.shape[-1])
        flat_bad = bad.reshape(-1, g.shape[-1])
        w, p = np.argwhere(flat_bad)[0]
        gap = float(flat_g[w, p])
        idx = tuple(int(i) for i in np.unravel_index(w, g.shape[:-1]))
        where = "" if flat_g.shape[0] == 1 else f" in world {idx[0] if len(idx) == 1 else idx}"
        if gap <= 0:
            what = "intersect or touch" if "boundary" not in names[p] else "sticks out of the workspace"
            raise InvalidWorldError(
                f"invalid sphere world{where}: {names[p]} {what} (gap {gap:.6g}, shortfall "
                f"{max(need - gap, -gap, 0.0) + 0.0:.6g}); move them apart or shrink the radii"
            )
        raise InvalidWorldError(
            f"invalid sphere world{where}: {names[p]} are {gap:.6g} apart, less than the required "
            f"separation {need:.6g} (Assumption 2: delta + sqrt(eps)); shortfall {need - gap:.6g}"
        )

    # ------------------------------------------------------------------ misc
    def contains(self, x: ArrayLike) -> NDArray[np.bool_]:
        """True where ``x`` (shape ``(..., n)``) lies in the open free space (not inside any sphere)."""
        x = np.asarray(x, dtype=np.float64)
        inside_ws = np.linalg.norm(x, axis=-1) < self.rho0
        if self.m == 0:
            return inside_ws
        d = np.linalg.norm(x[..., None, :] - self.obstacle_centers, axis=-1)
        return inside_ws & np.all(d > self.obstacle_radii, axis=-1)

    def replace(self, **changes: object) -> SphereWorld:
        """A copy with some fields replaced (validated again)."""
        fields = {
            "rho0": self.rho0,
            "obstacle_centers": self.obstacle_centers,
            "obstacle_radii": self.obstacle_radii,
            "target_center": self.target_center,
            "target_radius": self.target_radius,
            "separation": self.separation,
            "validate": True,
        }
        unknown = set(changes) - set(fields)
        if unknown:
            raise TypeError(f"unknown SphereWorld field(s): {sorted(unknown)}")
        fields.update(changes)
        return SphereWorld(**fields)  # type: ignore[arg-type]

    def __getitem__(self, idx: int) -> SphereWorld:
        """World ``idx`` of a 1-D batch, unbatched."""
        bs = self.batch_shape
        if not bs:
            raise IndexError("this SphereWorld has no batch axis")
        oc = np.broadcast_to(self.obstacle_centers, bs + (self.m, self.n))[idx]
        tc = np.broadcast_to(self.target_center, bs + (self.n,))[idx]
        return SphereWorld(
            self.rho0, oc, self.obstacle_radii, tc, self.target_radius, self.separation, validate=False
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly description (unbatched worlds)."""
        return {
            "rho0": self.rho0,
            "obstacle_centers": self.obstacle_centers.tolist(),
            "obstacle_radii": self.obstacle_radii.tolist(),
            "target_center": self.target_center.tolist(),
            "target_radius": self.target_radius,
            "separation": self.separation,
        }

    @classmethod
    def from_dict(cls, d: dict[str, object]) -> SphereWorld:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        allowed = {
            "rho0",
            "obstacle_centers",
            "obstacle_radii",
            "target_center",
            "target_radius",
            "separation",
        }
        unknown = set(d) - allowed
        if unknown:
            raise InvalidWorldError(f"unknown world key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        missing = allowed - {"separation"} - set(d)
        if missing:
            raise InvalidWorldError(f"world description lacks {sorted(missing)}")
        return cls(**d)  # type: ignore[arg-type]
