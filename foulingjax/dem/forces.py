"""Pair and wall force callables for :class:`foulingjax.dem.ForceField` built from the
interaction kernels (``pair_force(h, R_i, R_j)``, ``wall_force(h, R_i)``; positive =
repulsive, N; h the surface gap in m).

* :func:`dlvo_pair_force` / :func:`dlvo_wall_force`: any DLVO law of
  :mod:`foulingjax.interactions.dlvo` (Gregory/Czarnecki/Hamaker vdW, LSA/HHF/Bell EDL,
  Born) in the sphere-sphere (unequal radii) or sphere-plate geometry, as -dU/dh;
* :func:`agbangla_pair_force` / :func:`agbangla_wall_force`: the force forms of Agbangla et al. (2014)
  (eqs 10-14: Feke-Schowalter vdW, the paper's EDL forms, the non-overlap force).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..constants import VACUUM_PERMITTIVITY
from ..interactions.dlvo import DLVOModel, DLVOParams, dlvo_energy
from ..interactions.edl import edl_force_agbangla_sphere_plate, edl_force_agbangla_sphere_sphere
from ..interactions.shortrange import nonoverlap_force
from ..interactions.vdw import (vdw_force_feke_schowalter_sphere_plate,
                                vdw_force_feke_schowalter_sphere_sphere)

__all__ = ["dlvo_pair_force", "dlvo_wall_force", "agbangla_pair_force", "agbangla_wall_force"]


def _force(p, model):
    g = jax.grad(lambda x, q: dlvo_energy(x, q, model))
    return lambda h, q: -g(h, q)


def dlvo_pair_force(p: DLVOParams, model: DLVOModel = DLVOModel(geometry="sphere-sphere")):
    """Sphere-sphere DLVO force with the radii of each pair (p's own radius fields are
    replaced); zeta_particle and zeta_surface are the two particles' potentials."""
    if model.geometry != "sphere-sphere":
        raise ValueError("dlvo_pair_force needs model.geometry = 'sphere-sphere'")
    f = _force(p, model)

    def pair(h, ri, rj):
        h, ri, rj = jnp.broadcast_arrays(h, ri, rj)
        fv = jax.vmap(lambda hh, a, b: f(hh, p._replace(radius=a, radius2=b)))
        return fv(h.ravel(), ri.ravel(), rj.ravel()).reshape(h.shape)

    return pair


def dlvo_wall_force(p: DLVOParams, model: DLVOModel = DLVOModel()):
    """Sphere-plate DLVO force with each particle's radius."""
    if model.geometry != "sphere-plate":
        raise ValueError("dlvo_wall_force needs model.geometry = 'sphere-plate'")
    f = _force(p, model)

    def wall(h, ri):
        h, ri = jnp.broadcast_arrays(h, ri)
        fv = jax.vmap(lambda hh, a: f(hh, p._replace(radius=a)))
        return fv(h.ravel(), ri.ravel()).reshape(h.shape)

    return wall


def _agbangla(vdw, edl, hamaker, f_rep, kappa, f0, r_c, h_floor, vdw_range, vdw_floor):
    vf = h_floor if vdw_floor is None else vdw_floor

    def force(h, ri):
        f = vdw(h, ri, hamaker, h_floor=vf)
        if vdw_range is not None:
            f = jnp.where(h < vdw_range, f, 0.0)
        if f_rep > 0:
            f = f + edl(h, ri, jnp.sqrt(f_rep), kappa, permittivity=1.0 / VACUUM_PERMITTIVITY, h_floor=h_floor)
        if f0:
            f = f + nonoverlap_force(h, ri, f0, r_c, h_floor=h_floor)
        return f
    return force


def agbangla_pair_force(hamaker, f_pp, kappa, f0=0.0, r_c=0.01, h_floor=1e-12, vdw_range=None,
                       vdw_floor=None):
    """Agbangla et al. (2014) eqs (10), (11), (14) between equal spheres: Feke-Schowalter vdW, the
    EDL form with prefactor eps psi^2 = ``f_pp`` (N), the non-overlap force (F0, r_c).
    ``vdw_range``: the attraction is cut beyond this gap; ``vdw_floor``: it saturates
    below this gap (default ``h_floor``)."""
    f = _agbangla(vdw_force_feke_schowalter_sphere_sphere, edl_force_agbangla_sphere_sphere, hamaker, f_pp,
                 kappa, f0, r_c, h_floor, vdw_range, vdw_floor)
    return lambda h, ri, rj: f(h, ri)


def agbangla_wall_force(hamaker, f_pw, kappa, f0=0.0, r_c=0.01, h_floor=1e-12, vdw_range=None,
                       vdw_floor=None):
    """Agbangla et al. (2014) eqs (12), (13), (14) between a sphere and a wall (same options)."""
    return _agbangla(vdw_force_feke_schowalter_sphere_plate, edl_force_agbangla_sphere_plate, hamaker, f_pw,
                    kappa, f0, r_c, h_floor, vdw_range, vdw_floor)
