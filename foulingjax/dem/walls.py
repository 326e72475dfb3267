"""Walls and obstacles as signed-distance functions (jax-md has no walls).

Every wall is a small immutable object with ``distance(x) -> (s, n)``: s the distance
from the point x to the wall surface (positive on the fluid side, negative inside the
solid), n the unit normal pointing into the fluid at the closest surface point. A
sphere of radius R at x then has the gap s - R and the overlap R - s, and its contact
point is x - R n. The engine evaluates every wall for every particle (walls are few);
each (particle, wall) pair keeps its own tangential history.

Geometry builders for the published scenes are in :mod:`foulingjax.dem.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp

__all__ = ["Plane", "Box", "CylinderChannel", "SphereObstacle", "wall_distances"]


def _vec(v, x):
    """A constant 3-vector shaped to broadcast against x (..., 3) without rank promotion."""
    return jnp.asarray(v, x.dtype).reshape((1,) * (x.ndim - 1) + (-1,))


def _norm(v):
    n2 = jnp.sum(v**2, axis=-1, keepdims=True)
    return jnp.sqrt(jnp.where(n2 > 0, n2, 1.0)), n2 > 0


@dataclass(frozen=True)
class Plane:
    """Half-space wall: fluid on the side ``normal`` points to; ``point`` on the plane."""

    point: tuple
    normal: tuple

    def distance(self, x):
        """Signed distance to the plane and the unit normal into the fluid.

        Args:
            x: points, shape (..., 3) (m or the run's length unit).

        Returns:
            (s, n): s (...,) the signed distance (positive in the fluid, negative in the
            solid), n (..., 3) the unit normal pointing into the fluid at the closest
            surface point.
        """
        n = _vec(self.normal, x)
        n = n / jnp.sqrt(jnp.sum(n**2))
        s = jnp.sum((x - _vec(self.point, x)) * n, axis=-1)
        return s, jnp.broadcast_to(n, x.shape)


@dataclass(frozen=True)
class Box:
    """Solid axis-aligned box obstacle between corners ``lo`` and ``hi`` (fluid
    outside), e.g. the obstacles at the pore entrance of Agbangla et al. (2014). ``periodic`` (a
    tuple of box lengths or None per axis) makes the obstacle seen through periodic
    images along those axes (minimum image)."""

    lo: tuple
    hi: tuple
    periodic: tuple = (None, None, None)

    def distance(self, x):
        """Signed distance to the box surface (minimum image along its periodic axes) and the
        unit normal into the fluid.

        Args:
            x: points, shape (..., 3) (m or the run's length unit).

        Returns:
            (s, n): s (...,) the signed distance (positive in the fluid, negative in the
            solid), n (..., 3) the unit normal pointing into the fluid at the closest
            surface point.
        """
        lo = _vec(self.lo, x)
        hi = _vec(self.hi, x)
        c = 0.5 * (lo + hi)
        half = 0.5 * (hi - lo)
        d = x - c
        per = [p if p is not None else 0.0 for p in self.periodic]
        L = _vec(per, x)
        wrap = _vec([p is not None for p in self.periodic], x) > 0
        d = jnp.where(wrap, d - L * jnp.round(d / jnp.where(wrap, L, 1.0)), d)
        q = jnp.abs(d) - half
        outside = jnp.maximum(q, 0.0)
        lo_, ok = _norm(outside)
        dist_out = jnp.where(ok[..., 0], lo_[..., 0], 0.0)
        inside = jnp.minimum(jnp.max(q, axis=-1), 0.0)
        s = dist_out + inside
        # normal: outside -> direction of the clamped offset; inside -> face of largest q
        n_out = jnp.sign(d) * outside / lo_
        face = jnp.argmax(q, axis=-1)
        n_in = jnp.sign(d) * (_vec([0, 1, 2], x) == face[..., None])
        n = jnp.where(ok, n_out, n_in)
        return s, n


@dataclass(frozen=True)
class CylinderChannel:
    """Inside of a circular channel of radius ``radius`` along ``axis`` (0, 1, 2)
    through ``center`` (the two other coordinates): solid outside (the JKR microchannel study)."""

    radius: float
    axis: int = 0
    center: tuple = (0.0, 0.0)

    def distance(self, x):
        """Signed distance to the channel wall (positive inside the channel) and the unit normal into the fluid.

        Args:
            x: points, shape (..., 3) (m or the run's length unit).

        Returns:
            (s, n): s (...,) the signed distance (positive in the fluid, negative in the
            solid), n (..., 3) the unit normal pointing into the fluid at the closest
            surface point.
        """
        others = [i for i in range(3) if i != self.axis]
        c = _vec(self.center, x)
        rv = x[..., others] - c
        r, ok = _norm(rv)
        s = self.radius - jnp.where(ok[..., 0], r[..., 0], 0.0)
        n2 = -rv / r
        n = jnp.zeros(x.shape, x.dtype)
        n = n.at[..., others[0]].set(n2[..., 0]).at[..., others[1]].set(n2[..., 1])
        return s, n


@dataclass(frozen=True)
class SphereObstacle:
    """A fixed solid sphere (collector grain, a sphere of the Barros (MSc thesis) pack)."""

    center: tuple
    radius: float

    def distance(self, x):
        """Signed distance to the sphere surface (positive outside the sphere) and the unit normal into the fluid.

        Args:
            x: points, shape (..., 3) (m or the run's length unit).

        Returns:
            (s, n): s (...,) the signed distance (positive in the fluid, negative in the
            solid), n (..., 3) the unit normal pointing into the fluid at the closest
            surface point.
        """
        d = x - _vec(self.center, x)
        r, ok = _norm(d)
        s = jnp.where(ok[..., 0], r[..., 0], 0.0) - self.radius
        n = jnp.where(ok, d / r, _vec([1.0, 0.0, 0.0], x))
        return s, n


def wall_distances(walls, x):
    """Signed distances and fluid-side normals of every wall at every point.

    Args:
        walls: sequence of W wall objects with a ``distance`` method.
        x: points (N, 3).

    Returns:
        (s, n): s (N, W) and n (N, W, 3), as each wall's ``distance``. With no walls, W = 0.
    """
    if not walls:
        return (jnp.zeros(x.shape[:-1] + (0,), x.dtype),
                jnp.zeros(x.shape[:-1] + (0, 3), x.dtype))
    out = [w.distance(x) for w in walls]
    s = jnp.stack([o[0] for o in out], axis=-1)
    n = jnp.stack([o[1] for o in out], axis=-2)
    return s, n
