"""Mesh-scale Darcy fluid for two-way coupling (Henry's perspective, "porous media" approach;
Agbangla et al. (2014) eq 17; Barros (MSc thesis) eq 5.2).

The deposit is seen by the fluid only through its local solid fraction on a grid
(particle volumes spread by cloud-in-cell weights, :func:`solid_fraction_cic`); each
cell gets a permeability from the Kozeny-Carman law (:func:`kozeny_carman`), combined in
series with the permeability ``k_open`` of the particle-free flow path
(1/k = 1/k_open + 1/k_KC, so an empty cell conducts like the open channel and a
packed one like a packed bed); the pressure solves div(k/mu grad p) = 0 on the
cell-centred grid, two-point fluxes with harmonic-mean face permeabilities, a fixed
pressure drop between inlet and outlet faces, periodic or no-flow side faces. The linear
system is symmetric positive definite and solved matrix-free by conjugate gradients
(``jax.scipy.sparse.linalg.cg``, Jacobi-preconditioned). That solver is implemented with
``lax.custom_linear_solve``, so gradients go through the solve implicitly (one adjoint
CG solve), not through its iterations.

Outputs: flow rate, effective permeability k = mu Q L / (A dp) (Darcy's law, Agbangla et al. (2014)
eq 17 at fixed flow rate is the same ratio k/k0 = dp0/dp), the additional resistance
1/k - 1/k0, and the superficial velocity field at cell centres (interstitial velocity =
superficial / porosity), which the DEM uses as the fluid velocity seen.

What the mesh-scale model can and cannot capture: it resolves the flow diversion
between cells and the loss of conductance where the deposit grows, at the scale of the
grid; it cannot resolve pore-scale no-slip flow around individual grains (the pack of
Barros (MSc thesis) is 3x less permeable in pore-resolved CFD than Kozeny-Carman, a factor a
Darcy model only gets by recalibrating the Kozeny constant), lubrication, or the flow
through a single pore throat narrower than a cell.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.sparse.linalg import cg

__all__ = ["kozeny_carman", "cell_permeability", "DarcyGrid", "darcy_solve", "DarcyResult",
           "solid_fraction_cic", "sphere_solid_fraction", "fcc_pack_barros",
           "interpolate_velocity", "suspension_flow", "ball_points"]


def kozeny_carman(porosity, diameter, kozeny=5.0):
    """Kozeny-Carman permeability k = eps^3 d^2 / (36 K (1 - eps)^2) (Barros (MSc thesis) eq 5.2;
    K = 5 for beds of spheres gives the familiar 180). m^2 for d in m."""
    return porosity**3 * diameter**2 / (36.0 * kozeny * (1.0 - porosity) ** 2)


def cell_permeability(solid_fraction, diameter, k_open, kozeny=5.0, k_floor_ratio=1e-8):
    """Per-cell permeability: Kozeny-Carman in series with the open-path permeability,
    1/k = 1/k_open + 1/k_KC(1 - phi), floored at k_floor_ratio k_open (an entirely
    solid cell, so the system stays positive definite). Smooth in phi."""
    phi = jnp.clip(solid_fraction, 1e-9, 1.0 - 1e-9)
    kkc = kozeny_carman(1.0 - phi, diameter, kozeny)
    k = 1.0 / (1.0 / k_open + 1.0 / kkc)
    return jnp.maximum(k, k_floor_ratio * k_open)


class DarcyGrid(NamedTuple):
    """Cell-centred grid: ``shape`` (nx, ny, nz) cells over ``lengths`` (Lx, Ly, Lz) m;
    flow along ``axis``; ``periodic`` side axes (else no-flow)."""

    shape: tuple
    lengths: tuple
    axis: int = 0
    periodic: tuple = (False, True, True)

    @property
    def spacing(self):
        """Cell sizes (hx, hy, hz) = lengths / shape, m."""
        return tuple(L / n for L, n in zip(self.lengths, self.shape))


class DarcyResult(NamedTuple):
    """Solution of :func:`darcy_solve`.

    Attributes:
        pressure: cell-centred pressure (nx, ny, nz), Pa.
        flow_rate: volume flow rate through the outlet face, m^3/s.
        permeability: effective permeability of the whole domain, k = mu Q L / (A dp), m^2.
        velocity: superficial velocity at the cell centres (nx, ny, nz, 3), m/s.
        cg_residual: relative residual |A p - b| / |b| of the conjugate-gradient solve.
    """

    pressure: jnp.ndarray      # (nx, ny, nz) Pa
    flow_rate: jnp.ndarray     # m^3/s through the outlet
    permeability: jnp.ndarray  # effective k of the whole domain, m^2
    velocity: jnp.ndarray      # (nx, ny, nz, 3) superficial velocity at cell centres
    cg_residual: jnp.ndarray   # relative residual of the solve


def _shift(a, axis, s, periodic):
    """a shifted by s (+1: neighbour at i+1) along axis; zeros beyond a non-periodic end."""
    out = jnp.roll(a, -s, axis=axis)
    if not periodic:
        n = a.shape[axis]
        idx = jnp.arange(n)
        edge = (idx == n - 1) if s > 0 else (idx == 0)
        shape = [1] * a.ndim
        shape[axis] = n
        out = jnp.where(edge.reshape(shape), 0.0, out)
    return out


def darcy_solve(perm, grid: DarcyGrid, viscosity=1.0, dp=1.0, tol=1e-10, maxiter=5000, body_force=None):
    """Solve the Darcy pressure on ``grid`` for cell permeabilities ``perm`` (m^2) and a
    pressure drop ``dp`` (Pa) between the inlet (low index) and outlet faces of
    ``grid.axis``. ``body_force``: optional (nx, ny, nz, 3) force density on the fluid
    (N/m^3, e.g. the reaction of the drag on suspended particles), entering Darcy's law
    as u = -(k/mu)(grad p - f); its face values are the means of the two cells'.
    Returns :class:`DarcyResult`."""
    perm = jnp.asarray(perm)
    h = grid.spacing
    ax = grid.axis
    area = [h[1] * h[2], h[0] * h[2], h[0] * h[1]]
    # face conductances G = k_face A / (mu h), harmonic mean; G[a] couples i and i+1 on axis a
    G = []
    for a in range(3):
        per = grid.periodic[a] if a != ax else False
        kn = _shift(perm, a, 1, per)
        kf = jnp.where(kn > 0, 2.0 * perm * kn / (perm + jnp.where(kn > 0, kn, 1.0)), 0.0)
        G.append(kf * area[a] / (viscosity * h[a]))
    # boundary conductances: half a cell between the inlet/outlet face and the centre
    gb = perm * area[ax] / (viscosity * 0.5 * h[ax])
    n = perm.shape[ax]
    sl = [1] * 3
    sl[ax] = n
    pos = jnp.arange(n).reshape(sl)
    g_in = jnp.where(pos == 0, gb, 0.0)
    g_out = jnp.where(pos == n - 1, gb, 0.0)

    def matvec(p):
        out = (g_in + g_out) * p
        for a in range(3):
            per = grid.periodic[a] if a != ax else False
            pn = _shift(p, a, 1, per)
            flux = G[a] * (p - pn)                     # from i to i+1
            out = out + flux - _shift(flux, a, -1, per)
        return out

    diag = g_in + g_out
    for a in range(3):
        per = grid.periodic[a] if a != ax else False
        diag = diag + G[a] + _shift(G[a], a, -1, per)
    b = g_in * dp
    # body-force fluxes: S[a] across face i+1/2 (k_face A / mu) f_face = G[a] h[a] f_face;
    # at the inlet/outlet faces the cell's own k and f over the half cell
    S, s_in, s_out = [0.0] * 3, 0.0, 0.0
    if body_force is not None:
        f = jnp.asarray(body_force)
        for a in range(3):
            per = grid.periodic[a] if a != ax else False
            fa = f[..., a]
            S[a] = G[a] * h[a] * 0.5 * (fa + _shift(fa, a, 1, per))
            b = b - (S[a] - _shift(S[a], a, -1, per))
        sb = perm * area[ax] / viscosity * f[..., ax]
        s_in = jnp.where(pos == 0, sb, 0.0)
        s_out = jnp.where(pos == n - 1, sb, 0.0)
        b = b + s_in - s_out
    # scale: solve for p / dp with a Jacobi preconditioner
    p, _ = cg(matvec, b, x0=jnp.full(perm.shape, 0.5 * dp) * (1.0 - (pos + 0.5) / n) * 2.0,
              tol=tol, maxiter=maxiter, M=lambda r: r / diag)
    bb = jnp.sum(b**2)
    rr = jnp.sum((matvec(p) - b) ** 2)
    res = jnp.sqrt(jnp.where(bb > 0, rr / jnp.where(bb > 0, bb, 1.0), rr))
    q = jnp.sum(g_out * p + s_out)
    L = grid.lengths[ax]
    A = grid.lengths[(ax + 1) % 3] * grid.lengths[(ax + 2) % 3]
    k_eff = viscosity * q * L / (A * dp)
    # superficial velocity at centres: mean of the two face fluxes per axis / face area
    vel = []
    for a in range(3):
        per = grid.periodic[a] if a != ax else False
        flux = G[a] * (p - _shift(p, a, 1, per)) + S[a]  # face i+1/2
        if a == ax:
            f_lo = _shift(flux, a, -1, False) + g_in * (dp - p) + s_in
            f_hi = flux + g_out * p + s_out
        else:
            f_lo = _shift(flux, a, -1, per)
            f_hi = flux
        vel.append(0.5 * (f_lo + f_hi) / area[a])
    return DarcyResult(p, q, k_eff, jnp.stack(vel, axis=-1), res)


def suspension_flow(perm, porosity, grid: DarcyGrid, positions, drag_coeff, velocities, mask, flux,
                    viscosity=1.0, tol=1e-8, radii=None):
    """Darcy flow at an imposed flux through the inlet with suspended particles pushing
    on the fluid (two-way momentum coupling of the unresolved CFD-DEM kind): each particle
    with ``mask`` > 0 feels the drag gamma (u/eps - v) (u the superficial velocity, eps
    the cell ``porosity``, v its velocity) and the fluid feels the reaction. Spread on
    the grid by CIC (c = sum gamma / V_cell, c v = sum gamma v / V_cell), Darcy's law
    0 = -grad p - (mu/k) u + c (v - u/eps) is solved for u implicitly in u and with the
    particle velocities given (the last step's, in a DEM loop; the map from the old to
    the new fluid velocity is then a contraction, k c/eps / (mu + k c/eps) < 1):
    u = (k'/mu)(-grad p + c v), k' = k / (1 + k c / (mu eps)). The pressure drop that
    carries ``flux`` comes from superposing a unit-drop solve and a force-only solve.

    Particles moving with the fluid (v = u/eps) leave the flow as it is; held particles
    (v = 0) resist it with their Stokes drag. Returns (interstitial velocity (nx, ny,
    nz, 3), flux per unit pressure drop (the apparent conductance, k/k0 = its ratio to
    the particle-free value), pressure drop)."""
    c = solid_fraction_cic(positions, drag_coeff, grid, mask=mask, radii=radii)
    cv = jnp.stack([solid_fraction_cic(positions, drag_coeff * velocities[:, i], grid, mask=mask, radii=radii)
                    for i in range(3)], -1)
    k_eff = perm / (1.0 + perm * c / (viscosity * porosity))
    r1 = darcy_solve(k_eff, grid, viscosity=viscosity, dp=1.0, tol=tol)
    r2 = darcy_solve(k_eff, grid, viscosity=viscosity, dp=0.0, tol=tol, body_force=cv)
    # the particles could at most carry the whole flux themselves (dp -> 0); the imposed
    # flux is never reversed here
    dp = jnp.maximum((flux - r2.flow_rate) / r1.flow_rate, 1e-6 * flux / r1.flow_rate)
    u = (dp * r1.velocity + r2.velocity) / porosity[..., None]
    return u, flux / dp, dp


def _cic_stencil(positions, grid: DarcyGrid):
    """The 8 cloud-in-cell (trilinear) weights and cell indices of each position:
    periodic axes wrap, the others clamp to the end cells."""
    h = jnp.asarray(grid.spacing)
    shape = grid.shape
    s = positions / h[None, :] - 0.5
    i0 = jnp.floor(s)
    f = s - i0
    i0 = i0.astype(jnp.int32)
    for corner in itertools.product((0, 1), repeat=3):
        w = 1.0
        ids = []
        for a, d in enumerate(corner):
            w = w * (f[:, a] if d else 1 - f[:, a])
            ia = i0[:, a] + d
            ia = jnp.mod(ia, shape[a]) if grid.periodic[a] and a != grid.axis else jnp.clip(ia, 0, shape[a] - 1)
            ids.append(ia)
        yield w, tuple(ids)


# 32 points of a cubic lattice of spacing 1/2 (cell centres of a 4^3 split of [-1, 1]^3)
# that lie inside the unit ball: per-axis second moment 0.1875 (uniform ball: 0.2)
_g = (np.arange(4) + 0.5) / 2.0 - 1.0
_BALL = np.array([(x, y, z) for x in _g for y in _g for z in _g if x * x + y * y + z * z <= 1.0])


def ball_points():
    """The (32, 3) offsets, in units of the radius, over which ``solid_fraction_cic``
    spreads a particle given its radius."""
    return _BALL.copy()


def solid_fraction_cic(positions, volumes, grid: DarcyGrid, mask=None, radii=None):
    """Particle volume fraction on the grid by cloud-in-cell (trilinear) weights of each
    particle's volume (differentiable in positions and volumes). Periodic axes wrap,
    others clamp to the end cells. mask: (N,) weights (1 = counted).

    ``radii`` (N,): spread each particle over the 32 points of :func:`ball_points`
    scaled to its radius, V/32 each, instead of putting it all at its centre. Needed when
    a particle is not small against a cell: with point CIC a particle of radius a = h on
    a grid of spacing h goes whole into one cell when it sits at that cell's centre
    (solid fraction clipped at 1, 3/4 of its volume lost to the permeability) and into
    eight half-filled cells when it sits at a corner, so its resistance to the flow
    changed 6x with its position on the grid (tests/test_darcy.py); spread over its
    ball it varies by a few per cent."""
    if radii is not None:
        offs = jnp.asarray(_BALL, positions.dtype)
        m = offs.shape[0]
        positions = (positions[:, None, :] + jnp.asarray(radii, positions.dtype)[:, None, None] * offs[None]
                     ).reshape(-1, 3)
        volumes = jnp.repeat(jnp.asarray(volumes) / m, m)
        mask = None if mask is None else jnp.repeat(jnp.asarray(mask), m)
    vol = volumes if mask is None else volumes * mask
    out = jnp.zeros(grid.shape, positions.dtype)
    for w, ids in _cic_stencil(positions, grid):
        out = out.at[ids].add(w * vol)
    return out / float(np.prod(grid.spacing))


def interpolate_velocity(field, positions, grid: DarcyGrid):
    """Trilinear interpolation of a cell-centred (nx, ny, nz, 3) field at positions."""
    out = jnp.zeros(positions.shape, field.dtype)
    for w, ids in _cic_stencil(positions, grid):
        out = out + w[:, None] * field[ids]
    return out


def sphere_solid_fraction(centers, radius, grid: DarcyGrid, sub=8):
    """Exact-to-subsampling solid fraction of fixed spheres per cell (host, NumPy):
    ``sub``^3 points per cell, periodic images on the periodic axes."""
    h = np.asarray(grid.spacing)
    nx, ny, nz = grid.shape
    offs = (np.arange(sub) + 0.5) / sub
    ox, oy, oz = np.meshgrid(offs, offs, offs, indexing="ij")
    sub_pts = np.stack([ox.ravel(), oy.ravel(), oz.ravel()], 1) * h
    cx, cy, cz = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    corners = np.stack([cx.ravel(), cy.ravel(), cz.ravel()], 1) * h
    pts = corners[:, None, :] + sub_pts[None, :, :]           # (cells, sub^3, 3)
    L = np.asarray(grid.lengths)
    inside = np.zeros(pts.shape[:2], bool)
    for c in np.asarray(centers):
        d = pts - c
        for a in range(3):
            if grid.periodic[a] and a != grid.axis:
                d[..., a] -= L[a] * np.round(d[..., a] / L[a])
        inside |= np.sum(d**2, -1) < radius**2
    return inside.mean(1).reshape(grid.shape)


def fcc_pack_barros(diameter=0.01):
    """The sphere pack of Barros (MSc thesis) (sec. 4.1): 27 spheres of diameter 1 cm in three
    layers along the flow, in a 3.2 x 3.2 cm cross-section over L = 3 cm, porosity
    1 - 27 (pi/6) d^3 / (3.2 x 3.2 x 3.0 cm^3) = 0.539. The paper gives the lattice
    only as "fcc" with figures missing; here each layer is a 3 x 3 square array of
    pitch 3.2/3 cm and the middle layer is shifted by half a pitch (ABA stacking),
    periodic across the section. Returns (centers (27, 3), lengths (Lx, Ly, Lz))."""
    d = diameter
    lx, ly = 3.0 * d, 3.2 * d
    pitch = ly / 3.0
    cs = []
    for k in range(3):
        off = 0.5 * pitch if k == 1 else 0.0
        for i in range(3):
            for j in range(3):
                cs.append([(k + 0.5) * d, ((i + 0.5) * pitch + off) % ly,
                           ((j + 0.5) * pitch + off) % ly])
    return np.asarray(cs), (lx, ly, ly)


def _effective_k(perm, grid, viscosity=1.0):
    return darcy_solve(perm, grid, viscosity).permeability


effective_permeability = jax.jit(_effective_k, static_argnums=1)
