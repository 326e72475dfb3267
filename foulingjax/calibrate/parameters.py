"""Declarative fitted parameters: physical bounds, transforms to an unconstrained
space, fixed values, and Gaussian priors.

Transforms (value v <-> unconstrained z):

* ``log``     v = exp(z) without bounds, or v = exp(log lo + (log hi - log lo) sigmoid(z))
              with bounds (R_asp, Hamaker constant: positive, spanning decades);
* ``logit``   v = lo + (hi - lo) sigmoid(z), lo, hi default 0, 1 (S_cov);
* ``bounded`` the same map for any finite bounds (zeta potentials);
* ``identity`` v = z.

Optimisers work on z, so every iterate is inside the physical bounds by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Parameter", "ParameterSet"]

TRANSFORMS = ("log", "logit", "bounded", "identity")


@dataclass(frozen=True)
class Parameter:
    """One fitted (or fixed) parameter.

    Attributes:
        name: the parameter's name (as used by the model, e.g. ``asperity_radius``).
        value: start value (or the value, when fixed), in ``unit``.
        lower: lower bound, or None.
        upper: upper bound, or None.
        transform: map to the unconstrained space, one of ``TRANSFORMS`` (module docstring).
        fixed: the parameter is held at ``value``, not fitted.
        prior: Gaussian prior (mean, standard deviation) on the value, or None.
        unit: the unit of the value, for reports (e.g. "m", "J").

    Raises:
        ValueError: on an unknown transform, missing bounds for "bounded", bounds on a free
            "identity" parameter (they would not be enforced), lower >= upper,
            a non-positive value or lower bound for "log", a free start value not strictly
            inside the bounds, or a malformed prior.
    """

    name: str
    value: float
    lower: Optional[float] = None
    upper: Optional[float] = None
    transform: str = "identity"
    fixed: bool = False
    #: Gaussian prior (mean, standard deviation) on the value, or None
    prior: Optional[tuple] = None
    unit: str = ""

    def __post_init__(self):
        if self.transform not in TRANSFORMS:
            raise ValueError(f"parameter {self.name}: transform must be one of {', '.join(TRANSFORMS)}; "
                             f"got {self.transform!r}")
        lo, hi = self.lower, self.upper
        if self.transform in ("logit", "bounded") and (lo is None or hi is None):
            if self.transform == "logit":
                object.__setattr__(self, "lower", 0.0 if lo is None else lo)
                object.__setattr__(self, "upper", 1.0 if hi is None else hi)
            else:
                raise ValueError(f"parameter {self.name}: 'bounded' needs lower and upper")
        lo, hi = self.lower, self.upper
        if self.transform == "identity" and not self.fixed and (lo is not None or hi is not None):
            # v = z: nothing would keep the optimiser inside the bounds
            raise ValueError(f"parameter {self.name}: bounds ({lo}, {hi}) need a transform that enforces them "
                             f"('bounded', 'logit' or 'log'); transform 'identity' leaves the value unbounded")
        if lo is not None and hi is not None and not lo < hi:
            raise ValueError(f"parameter {self.name}: lower must be < upper; got [{lo}, {hi}]")
        if self.transform == "log" and ((lo is not None and lo <= 0) or self.value <= 0):
            raise ValueError(f"parameter {self.name}: 'log' needs positive values and bounds; "
                             f"got value {self.value}, lower {lo}")
        inside = (lo is None or self.value > lo) and (hi is None or self.value < hi)
        if not inside and not self.fixed:
            raise ValueError(f"parameter {self.name}: start value must lie strictly inside "
                             f"({lo}, {hi}); got {self.value}")
        if self.prior is not None and not (len(self.prior) == 2 and self.prior[1] > 0):
            raise ValueError(f"parameter {self.name}: prior must be (mean, sd > 0); got {self.prior}")

    @property
    def bounded(self):
        """Whether both bounds are set."""
        return self.lower is not None and self.upper is not None

    def to_z(self, v):
        """Map a value to the unconstrained space (inverse of :meth:`from_z`).

        Args:
            v: the value (a scalar or array, in ``unit``), strictly inside the bounds of
                a sigmoid-mapped transform.

        Returns:
            z: v for "identity", log v for unbounded "log", logit of the normalised
            position (in log v for bounded "log") otherwise.
        """
        t = self.transform
        if t == "identity":
            return v
        if t == "log":
            if not self.bounded:
                return jnp.log(v)
            a, b = math.log(self.lower), math.log(self.upper)
            s = (jnp.log(v) - a) / (b - a)
            return jnp.log(s) - jnp.log1p(-s)
        s = (v - self.lower) / (self.upper - self.lower)
        return jnp.log(s) - jnp.log1p(-s)

    def from_z(self, z):
        """Map an unconstrained z to the value (module docstring).

        Args:
            z: the unconstrained coordinate.

        Returns:
            The value, inside the bounds for the sigmoid-mapped transforms.
        """
        t = self.transform
        if t == "identity":
            return z
        if t == "log":
            if not self.bounded:
                return jnp.exp(z)
            a, b = math.log(self.lower), math.log(self.upper)
            # clip: exp(log(hi)) may round one ulp above hi
            return jnp.clip(jnp.exp(a + (b - a) * jax.nn.sigmoid(z)), self.lower, self.upper)
        return self.lower + (self.upper - self.lower) * jax.nn.sigmoid(z)

    def sample_unit(self, u):
        """Map u in (0, 1) to a start value (log-uniform for 'log')."""
        if not self.bounded:
            raise ValueError(f"parameter {self.name}: multi-start needs bounds")
        if self.transform == "log":
            a, b = math.log(self.lower), math.log(self.upper)
            return float(np.exp(a + (b - a) * u))
        return float(self.lower + (self.upper - self.lower) * u)


@dataclass
class ParameterSet:
    """An ordered set of :class:`Parameter` with unique names; the unconstrained vector z
    holds the free ones in this order.

    Attributes:
        parameters: the parameters, fixed and free.

    Raises:
        ValueError: if two parameters share a name.
    """

    parameters: list = field(default_factory=list)

    def __post_init__(self):
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"parameter names must be unique; got {names}")

    @property
    def free(self):
        """The free (fitted) parameters, in order."""
        return [p for p in self.parameters if not p.fixed]

    @property
    def names(self):
        """Names of the free parameters, in the order of z."""
        return [p.name for p in self.free]

    def values(self):
        """Start (or fixed) values of all parameters, by name."""
        return {p.name: p.value for p in self.parameters}

    def z0(self, start=None):
        """The unconstrained start vector of the free parameters.

        Args:
            start: optional values by name overriding the parameters' own start values.

        Returns:
            z as a 1-D array, one entry per free parameter.
        """
        start = self.values() if start is None else {**self.values(), **start}
        return jnp.asarray([float(p.to_z(jnp.asarray(start[p.name], float))) for p in self.free])

    def unpack(self, z):
        """Unconstrained vector -> dict of all values (fixed ones included)."""
        out = {p.name: jnp.asarray(p.value) for p in self.parameters if p.fixed}
        for k, p in enumerate(self.free):
            out[p.name] = p.from_z(z[k])
        return out

    def jacobian_diag(self, z):
        """dv/dz for each free parameter (the transforms are elementwise)."""
        return jnp.asarray([jax.grad(p.from_z)(z[k]) for k, p in enumerate(self.free)])

    def at_bounds(self, z, grad, eps=1e-4):
        """Free parameters pinned at a bound: a bounded transform whose normalised
        position sigmoid(z) is within ``eps`` of 0 or 1 while the gradient of the loss
        pushes further out. Returns (mask over the free parameters, ["name (lower)",
        ...]). The optimiser's convergence test ignores these components (a projected
        gradient): a sigmoid-mapped parameter reaches its bound only as z -> -+inf, with
        a gradient that decays but never meets a tolerance."""
        z, grad = np.asarray(z, float), np.asarray(grad, float)
        mask, names = np.zeros(z.shape, bool), []
        for k, p in enumerate(self.free):
            if not (p.bounded and p.transform in ("log", "logit", "bounded")):
                continue
            s = 1.0 / (1.0 + np.exp(-z[k]))
            if s < eps and grad[k] > 0:
                mask[k] = True
                names.append(f"{p.name} (lower)")
            elif s > 1.0 - eps and grad[k] < 0:
                mask[k] = True
                names.append(f"{p.name} (upper)")
        return mask, names

    def prior_residuals(self, values):
        """Residuals (v - mean) / sd of the Gaussian priors of the free parameters.

        Args:
            values: parameter values by name.

        Returns:
            A 1-D array, one entry per free parameter with a prior (empty if none).
        """
        r = [(values[p.name] - p.prior[0]) / p.prior[1] for p in self.free if p.prior is not None]
        return jnp.asarray(r) if r else jnp.zeros((0,))

    def design(self, n, method="lhs", seed=0):
        """n start points (dicts) from a Latin-hypercube or Sobol design over the bounds."""
        d = len(self.free)
        rng = np.random.default_rng(seed)
        if method == "lhs":
            u = (rng.permuted(np.tile(np.arange(n), (d, 1)), axis=1).T + rng.random((n, d))) / n
        elif method == "sobol":
            from scipy.stats import qmc  # scipy is a dependency of jax

            m = max(int(np.ceil(np.log2(max(n, 1)))), 0)
            u = qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]  # balanced: 2^m points
        else:
            raise ValueError(f"design must be 'lhs' or 'sobol'; got {method!r}")
        u = np.clip(u, 1e-6, 1 - 1e-6)
        return [{p.name: p.sample_unit(u[i, k]) for k, p in enumerate(self.free)} for i in range(n)]


def parameter_from_spec(name, spec):
    """A :class:`Parameter` from a TOML ``[parameters.NAME]`` table (value, lower, upper,
    transform, fixed, prior = [mean, sd], unit)."""
    prior = tuple(spec["prior"]) if "prior" in spec else None
    return Parameter(name, float(spec["value"]), spec.get("lower"), spec.get("upper"),
                     spec.get("transform", "identity"), bool(spec.get("fixed", False)), prior,
                     spec.get("unit", ""))
