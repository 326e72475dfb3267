"""Stokes resistance of a fixed deposit by the force-coupling method (Agbangla et al. (2014) sec. 2.1,
eqs 2-3 at the monopole level, and the resistance problem of sec. 2.4, eqs 15-16).

Why this module exists next to :mod:`foulingjax.dem.darcy`: the mesh-scale Darcy fluid
lets the flow go round an attached particle at the cost of a potential-flow pressure
force, so an attached particle costs ~12x less resistance there than in Stokes flow
(measured in the pore scene; see its module docstring). Agbangla et al. (2014) computes its k/k0 with
Stokes flow (FCM). This module solves that Stokes problem for a given deposit, so the
pore scene can report the deposit's Stokes permeability beside the Darcy one and say
how much of the gap to the paper's numbers is the fluid model and how much the deposit.

Discretisation:
- Fluid: incompressible Stokes, viscosity mu, on a staggered (MAC) grid, second order.
  - Streamwise x: inlet at x = 0 with a uniform velocity U (u = U, v = w = 0); outlet at
    x = X with du/dx = 0, dv/dx = dw/dx = 0, and p = 0 half a cell past it.
  - Periodic in y and z, as in Agbangla et al. (2014).
  - Obstacles by penalisation: a Brinkman term alpha u with alpha = ``penalty`` mu / h^2
    on every velocity node inside a solid; a fluid node next to a solid one gets the
    wall friction mu / h (1/d - 1/h) of the wall at its true distance d (second order
    in a slit's width instead of first).
  - The obstacles must not vary along z (Agbangla et al.'s do not). Then a discrete Fourier
    transform in z decouples the problem into one 2D (x, y) problem per z wavenumber,
    with the exact symbols of the MAC z-differences.
- Solver: each 2D problem is a Hermitian saddle-point system. It is factorised once per
  geometry by SuperLU (:func:`scipy.sparse.linalg.splu`), after which a solve is a pair
  of triangular solves per mode.
  - Why SuperLU and not a JAX Krylov solver: a 3D Stokes-Brinkman solve by
    FFT-preconditioned CG in JAX took 30 s (float32) and stalled.
  - The mode-wise factorisation takes seconds once, then ~0.1 s per solve.
- Particles: FCM monopoles.
  - A particle's force is spread onto the grid with the Gaussian envelope of width
    sigma = a / sqrt(pi) (Agbangla et al. (2014) eq 3; Maxey and Patel), and its velocity is the same
    Gaussian average of the fluid velocity.
  - The discrete weights of each particle are normalised to sum to one, so the force
    put into the fluid is exactly the particle's.
  - Dipoles (Agbangla et al.'s second term) are left out: they improve the near field, and
    their net force is zero. With them left out, the isolated sphere's drag at 4 cells
    per diameter is within ~10 % of 6 pi mu a U (tests/test_stokes.py).
- Resistance problem (Agbangla et al. (2014) sec. 2.4): the forces on the fixed particles are those
  that make their FCM velocities zero. The mobility matrix J L^-1 J^T is symmetric
  positive definite, so conjugate gradients solve it, one Stokes solve per iteration
  (Agbangla et al. (2014) iterates eqs 15-16 by penalty instead).

Outputs:
- the fluid velocity, pressure and pressure drop;
- k/k0 at the fixed flow rate = dp0 / dp (Agbangla et al. (2014) eq 17).

Not differentiable: this runs on the host (NumPy/SciPy). It is a diagnostic of a given
deposit; the differentiable fluid of the coupled runs is the Darcy one.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["StokesChannel", "fcm_sigma"]


def fcm_sigma(radius):
    """Width of the FCM monopole envelope, sigma = a / sqrt(pi) (Maxey and Patel; Agbangla et al. (2014)
    eq 3): a force spread this way moves the fluid at the sphere with the Stokes
    mobility 1 / (6 pi mu a)."""
    return radius / math.sqrt(math.pi)


def _per_diff(n):
    """Forward difference with periodic wrap, (q_{j+1} - q_j), as an n x n matrix."""
    e = np.ones(n)
    m = sp.diags([-e, e[:-1]], [0, 1], format="lil")
    m[n - 1, 0] = 1.0
    return m.tocsr()


class StokesChannel:
    """Stokes flow in a box [0, X] x [0, Y] x [0, Z], on ``shape`` = (nx, ny, nz) cells.

    ``solid_xy(x, y)`` (vectorised, NumPy) marks the obstacles, which must not vary
    along z. ``penalty`` sets alpha = penalty mu / h_min^2 on velocity nodes inside them.
    The factorisation is done in the constructor; it is then reused for every solve."""

    def __init__(self, shape, lengths, solid_xy=None, viscosity=1.0, penalty=1e4):
        self.shape = nx, ny, nz = tuple(int(n) for n in shape)
        self.lengths = tuple(float(L) for L in lengths)
        if min(self.shape) < 3:
            raise ValueError(f"shape must have at least 3 cells per side; got {shape}")
        if not all(L > 0 and math.isfinite(L) for L in self.lengths):
            raise ValueError(f"lengths must be positive; got {lengths}")
        if not (viscosity > 0 and penalty > 0):
            raise ValueError(f"viscosity and penalty must be positive; got {viscosity}, {penalty}")
        self.h = hx, hy, hz = tuple(L / n for L, n in zip(self.lengths, self.shape))
        self.mu = float(viscosity)
        alpha = penalty * self.mu / min(self.h) ** 2
        # node positions (x, y) of the three velocity components and of the pressure
        xc = (np.arange(nx) + 0.5) * hx
        yc = (np.arange(ny) + 0.5) * hy
        xf = np.arange(1, nx + 1) * hx  # u faces 1..nx (face 0 is the inlet)
        yf = np.arange(1, ny + 1) * hy  # v face j sits between cells j and j+1
        solid = solid_xy or (lambda x, y: np.zeros(np.broadcast(x, y).shape, bool))
        gx = lambda a, b: np.meshgrid(a, b, indexing="ij")  # noqa: E731
        # obstacles: nodes inside a solid get the penalty alpha (velocity ~0 there). A
        # fluid node next to a solid node would then see the wall at that solid node,
        # up to a cell beyond the true wall (first order in a slit's width). So each
        # fluid node with a solid neighbour along +-x or +-y gets the friction of a wall
        # at its true distance d instead, mu / h (1/d - 1/h): the wall's shear stress
        # mu u / d over the node's face, less what the stencil already charges. That
        # stays a diagonal term, so the system stays symmetric.
        period_y = self.lengths[1]

        def coeff(xs, ys):
            X_, Y_ = gx(xs, ys)
            inside = np.asarray(solid(X_, np.mod(Y_, period_y)), bool)
            a = np.where(inside, alpha, 0.0)
            frac = (np.arange(1, 65)) / 64.0
            for ax_, hh in ((0, hx), (1, hy)):
                for sgn in (-1.0, 1.0):
                    nb = [X_.copy(), Y_.copy()]
                    nb[ax_] = nb[ax_] + sgn * hh
                    nb_solid = np.asarray(solid(nb[0], np.mod(nb[1], period_y)), bool)
                    edge = ~inside & nb_solid
                    if not edge.any():
                        continue
                    d = np.full(X_.shape, hh)
                    for f in frac[::-1]:  # the smallest f at which the segment enters the solid
                        q = [X_.copy(), Y_.copy()]
                        q[ax_] = q[ax_] + sgn * f * hh
                        d = np.where(np.asarray(solid(q[0], np.mod(q[1], period_y)), bool), f * hh, d)
                    d = np.maximum(d - 0.5 * hh / 64.0, 0.05 * hh)
                    a = a + np.where(edge, self.mu / hh * (1.0 / d - 1.0 / hh), 0.0)
            return a, inside

        self.alpha_u, su = coeff(xf, yc)
        self.alpha_v, sv = coeff(xc, yf)
        self.alpha_w, sw = coeff(xc, yc)  # w nodes sit over cell centres in (x, y)
        self.fluid_cell = ~sw
        self._alpha = alpha
        self._nodes = (gx(xf, yc), gx(xc, yf), gx(xc, yc))
        self._build()

    # ----------------------------------------------------------------------------------
    def _build(self):
        nx, ny, nz = self.shape
        hx, hy, hz = self.h
        mu = self.mu
        Iy, Ix = sp.identity(ny), sp.identity(nx)
        Ly = (_per_diff(ny).T @ _per_diff(ny) * -1.0) / hy**2  # periodic second difference
        # x second differences: u at faces 1..nx (face 0 Dirichlet, outlet face Neumann);
        # v, w at cell centres (inlet Dirichlet 0 by a mirrored ghost, outlet Neumann)
        e = np.ones(nx)
        Lxf = sp.diags([e[:-1], -2 * e, e[:-1]], [-1, 0, 1], format="lil")
        Lxf[nx - 1, nx - 1] = -1.0
        Lxc = sp.diags([e[:-1], -2 * e, e[:-1]], [-1, 0, 1], format="lil")
        Lxc[0, 0] = -3.0
        Lxc[nx - 1, nx - 1] = -1.0
        Lxf, Lxc = Lxf.tocsr() / hx**2, Lxc.tocsr() / hx**2
        # x pressure gradient at faces 1..nx: (p_i - p_{i-1}) / hx, with p = 0 in a ghost
        # cell past the outlet; the divergence is then exactly minus its transpose
        # face k (k = 1..nx, row k-1) lies between cells k-1 and k; p_k is 0 for k = nx
        Gx1 = sp.diags([-e, e[:-1]], [0, 1], shape=(nx, nx)).tocsr() / hx
        Gy1 = _per_diff(ny) / hy
        kron = sp.kron
        self._Lu_xy = kron(Lxf, Iy) + kron(sp.identity(nx), Ly)
        self._Lc_xy = kron(Lxc, Iy) + kron(Ix, Ly)
        self._Gx = kron(Gx1, Iy)
        self._Gy = kron(Ix, Gy1)
        self._n2 = nx * ny
        au = sp.diags(self.alpha_u.ravel())
        av = sp.diags(self.alpha_v.ravel())
        aw = sp.diags(self.alpha_w.ravel())
        self._modes = []
        n2 = self._n2
        for m in range(nz // 2 + 1):
            th = 2.0 * math.pi * m / nz
            lz = -(2.0 - 2.0 * math.cos(th)) / hz**2
            gz = (np.exp(1j * th) - 1.0) / hz
            I2 = sp.identity(n2)
            Au = -mu * (self._Lu_xy + lz * I2) + au
            Av = -mu * (self._Lc_xy + lz * I2) + av
            Aw = -mu * (self._Lc_xy + lz * I2) + aw
            G = sp.vstack([self._Gx, self._Gy, gz * I2])
            A = sp.block_diag([Au, Av, Aw])
            if m == 0:
                # the z-uniform pressure mode: w does not couple to p; a tiny negative
                # pressure block keeps the quasi-definite form (no effect at 1e-10)
                G = sp.vstack([self._Gx, self._Gy, 0.0 * I2])
            K = sp.bmat([[A, G], [G.conj().T, -1e-10 * I2]]).tocsc()
            if m == 0:
                K = K.real.tocsc()
            lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
            self._modes.append(lu)

    # ----------------------------------------------------------------------------------
    def solve(self, force=None, inlet_velocity=1.0):
        """Velocity (u, v, w) and pressure p for a body-force density ``force`` = (fu, fv,
        fw) on the velocity nodes (arrays of shapes (nx, ny, nz)), inlet velocity U."""
        nx, ny, nz = self.shape
        hx = self.h[0]
        n2 = self._n2
        if force is None:
            force = tuple(np.zeros(self.shape) for _ in range(3))
        fh = [np.fft.rfft(np.asarray(f, float), axis=2) for f in force]
        out = [np.zeros((nx, ny, nz // 2 + 1), complex) for _ in range(4)]
        for m, lu in enumerate(self._modes):
            b = np.zeros(4 * n2, complex)
            for c in range(3):
                b[c * n2:(c + 1) * n2] = fh[c][:, :, m].ravel()
            if m == 0:
                # inlet u = U: the Laplacian neighbour of the first u face, and the
                # known flux into the first cell column in the continuity rows
                bu0 = np.zeros((nx, ny))
                bu0[0] = self.mu * inlet_velocity * nz / hx**2
                b[:n2] += bu0.ravel()
                bp = np.zeros((nx, ny))
                bp[0] = -inlet_velocity * nz / hx  # continuity rows hold -div u
                b[3 * n2:] += bp.ravel()
            x = lu.solve(b.real) if m == 0 else lu.solve(b)
            for c in range(4):
                out[c][:, :, m] = x[c * n2:(c + 1) * n2].reshape(nx, ny)
        return tuple(np.fft.irfft(o, n=nz, axis=2) for o in out)

    def pressure_drop(self, p):
        """Mean pressure over the first cell column minus that over the last."""
        return float(p[0].mean() - p[-1].mean())

    # ----------------------------------------------------------------------------------
    def fcm_operator(self, centres, radius):
        """Sparse J (3N x n_nodes): row 3i + c averages velocity component c over particle
        i's Gaussian (weights summing to 1); J^T spreads forces, divided by the cell
        volume to give a force density. Gaussian cut at 3 sigma; periodic in y and z."""
        centres = np.atleast_2d(np.asarray(centres, float))
        sig = fcm_sigma(radius)
        cut = 3.0 * sig
        nx, ny, nz = self.shape
        hx, hy, hz = self.h
        Y, Z = self.lengths[1], self.lengths[2]
        rows, cols, vals = [], [], []
        offsets = (0, nx * ny * nz, 2 * nx * ny * nz)
        # node coordinates per component: x, y and z offsets in cells
        stag = ((1.0, 0.5, 0.5), (0.5, 1.0, 0.5), (0.5, 0.5, 1.0))
        for i, X0 in enumerate(centres):
            for c, (ox, oy, oz) in enumerate(stag):
                ix = np.arange(math.floor((X0[0] - cut) / hx - ox) , math.ceil((X0[0] + cut) / hx - ox) + 1)
                ix = ix[(ix >= 0) & (ix < nx)]
                jy = np.arange(math.floor((X0[1] - cut) / hy - oy), math.ceil((X0[1] + cut) / hy - oy) + 1)
                kz = np.arange(math.floor((X0[2] - cut) / hz - oz), math.ceil((X0[2] + cut) / hz - oz) + 1)
                dx = (ix + ox) * hx - X0[0]
                dy = (jy + oy) * hy - X0[1]
                dz = (kz + oz) * hz - X0[2]
                wx, wy, wz = (np.exp(-d**2 / (2 * sig**2)) for d in (dx, dy, dz))
                w = wx[:, None, None] * wy[None, :, None] * wz[None, None, :]
                w /= w.sum()
                I, Jj, Kk = np.meshgrid(ix, np.mod(jy, ny), np.mod(kz, nz), indexing="ij")
                idx = offsets[c] + (I * ny + Jj) * nz + Kk
                rows.append(np.full(idx.size, 3 * i + c))
                cols.append(idx.ravel())
                vals.append(w.ravel())
        del Y, Z
        n = 3 * nx * ny * nz
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(3 * len(centres), n))

    def _field(self, vec):
        n = np.prod(self.shape)
        return tuple(vec[c * n:(c + 1) * n].reshape(self.shape) for c in range(3))

    def cell_velocity(self, vel, inlet_velocity=1.0):
        """The staggered (u, v, w) of :meth:`solve` averaged to cell centres, (nx, ny, nz, 3)."""
        u, v, w = vel
        uf = np.concatenate([np.full((1,) + u.shape[1:], float(inlet_velocity)), u], 0)
        return np.stack([0.5 * (uf[1:] + uf[:-1]), 0.5 * (v + np.roll(v, 1, 1)), 0.5 * (w + np.roll(w, 1, 2))], -1)

    def resistance(self, centres, radius, inlet_velocity=1.0, tol=1e-6, maxiter=500, x0=None):
        """Agbangla et al. (2014) sec. 2.4: forces on the fixed particles at ``centres`` (N x 3) that
        hold them at rest in the flow. Returns (forces exerted on the fluid by the
        particles, N x 3; the pressure field; the velocity field; CG iterations).
        Conjugate gradients on the mobility matrix M = J L^-1 J^T / dV, from ``x0`` (N x 3
        forces, e.g. those of the same particles at the previous solve) if given."""
        vol = float(np.prod(self.h))
        u0 = self.solve(inlet_velocity=inlet_velocity)
        if len(centres) == 0:
            return np.zeros((0, 3)), u0[3], u0[:3], 0
        J = self.fcm_operator(centres, radius)
        v0 = J @ np.concatenate([c.ravel() for c in u0[:3]])

        def mob(F):
            f = J.T @ F / vol
            sol = self.solve(self._field(f), inlet_velocity=0.0)
            return J @ np.concatenate([c.ravel() for c in sol[:3]])

        counter = [0]

        def cb(_):
            counter[0] += 1

        n = J.shape[0]
        op = spla.LinearOperator((n, n), matvec=mob, dtype=float)
        # a fixed sphere in a local flow v needs about 6 pi mu a v: the isolated-particle
        # mobility as the preconditioner. Iterations grow with the deposit (34 / 94 / 159
        # for 50 / 150 / 300 particles of a random deposit, ~0.07 s each); the inverse of
        # the free-space Rotne-Prager-Yamakawa mobility did little better (28 for 50) and
        # is not positive definite under the minimum image of the periodic directions
        scale = 6.0 * math.pi * self.mu * radius
        prec = spla.LinearOperator((n, n), matvec=lambda r: scale * r, dtype=float)
        F, info = spla.cg(op, -v0, rtol=tol, maxiter=maxiter, callback=cb, M=prec,
                          x0=None if x0 is None else np.asarray(x0, float).ravel())
        if info != 0:
            raise RuntimeError(f"Stokes resistance problem did not converge in {maxiter} iterations "
                               f"(N = {len(centres)} fixed particles, tol = {tol})")
        f = J.T @ F / vol
        sol = self.solve(self._field(f), inlet_velocity=inlet_velocity)
        return F.reshape(-1, 3), sol[3], sol[:3], counter[0]

    def permeability_ratio(self, centres, radius, inlet_velocity=1.0, tol=1e-6):
        """k/k0 at fixed flow rate (Agbangla et al. (2014) eq 17): the pressure drop of the empty
        geometry over that with the fixed particles held at rest."""
        dp0 = self.pressure_drop(self.solve(inlet_velocity=inlet_velocity)[3])
        _, p, _, _ = self.resistance(centres, radius, inlet_velocity, tol)
        return dp0 / self.pressure_drop(p)
