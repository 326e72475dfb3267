"""Validation of physical inputs and outputs at the public entry points.

Every kernel that takes a physical parameter states its allowed range once, beside the
function, as a dict ``{name: (interval, unit)}``; :func:`require` then applies it:

- with concrete values (plain numbers or arrays, outside ``jit``), a value outside its
  range raises a ValueError naming the parameter, the range with its unit and the value
  given, before anything compiles;
- with traced values (inside ``jit``, ``grad`` or ``vmap``), where raising is impossible,
  it returns a traced boolean, and :func:`nan_unless` turns every output of an invalid
  call into NaN, so that an invalid input never gives a finite number.

Intervals are written as in mathematics (``"(0, 1)"``, ``"[0, inf)"``); NaN lies in no
interval, and infinity only in one whose closed end is ``inf``.

Example::

    RANGES = {"porosity": ("(0, 1)", ""), "velocity": ("(0, inf)", "m/s")}

    def kernel(porosity, velocity):
        ok = require(RANGES, porosity=porosity, velocity=velocity)
        return nan_unless(ok, ...)
"""

from __future__ import annotations

import functools
import inspect
import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["require", "require_one", "nan_unless", "is_traced", "check_output", "validated"]


def is_traced(x):
    """Whether ``x`` (or a leaf of it) is a JAX tracer (inside ``jit``/``grad``/``vmap``)."""
    return any(isinstance(v, jax.core.Tracer) for v in jax.tree_util.tree_leaves(x))


@functools.lru_cache(maxsize=None)
def _interval(text):
    # parsed once per interval text: the checks run on every call of a kernel
    from .declare import Interval
    return Interval(text)


def _traced_ok(x, iv):
    x = jnp.asarray(x)
    lo = (x >= iv.lo) if iv.lo_closed else (x > iv.lo)
    hi = (x <= iv.hi) if iv.hi_closed else (x < iv.hi)
    return lo & hi & ~jnp.isnan(x)


def require_one(name, value, interval, unit=""):
    """Check one parameter against its interval.

    Args:
        name: the parameter's name, as the user writes it.
        value: a number, an array or a traced value.
        interval: the allowed interval, e.g. ``"(0, 1]"``.
        unit: its unit, shown in the message.

    Returns:
        ``True`` for a concrete valid value; inside ``jit`` a traced boolean array of the
        value's shape (elementwise).

    Raises:
        ValueError: a concrete value (any element) outside the interval, NaN included.
    """
    if value is None:
        return True
    iv = _interval(interval)
    if is_traced(value):
        return _traced_ok(value, iv)
    a = np.asarray(value)
    if a.dtype.kind in "OUSb":
        raise ValueError(f"{name} must be a number in {interval}{' ' + unit if unit else ''}; got {value!r}")
    if np.iscomplexobj(a):
        raise ValueError(f"{name} must be a real number in {interval}{' ' + unit if unit else ''}; got {value!r}")
    a = a.astype(float)
    lo = (a >= iv.lo) if iv.lo_closed else (a > iv.lo)
    hi = (a <= iv.hi) if iv.hi_closed else (a < iv.hi)
    good = lo & hi & ~np.isnan(a)
    if a.size == 0:
        raise ValueError(f"{name} must be a number in {interval}{' ' + unit if unit else ''}; got an empty array")
    if not good.all():
        bad = a.ravel()[~good.ravel()][0]
        raise ValueError(f"{name} must be in {interval}{' ' + unit if unit else ''}; got {float(bad)!r}")
    return True


def require(ranges, **values):
    """Check several parameters against a range table.

    Args:
        ranges: ``{name: (interval, unit)}``.
        **values: the parameters by name (each must appear in ``ranges``; None skips).

    Returns:
        The conjunction of :func:`require_one` over the parameters (a traced boolean
        inside ``jit``).
    """
    ok = True
    for name, v in values.items():
        interval, unit = ranges[name]
        r = require_one(name, v, interval, unit)
        if r is not True:
            ok = r if ok is True else ok & r
    return ok


def nan_unless(ok, tree):
    """Every floating leaf of ``tree`` where ``ok``, NaN where not (``ok`` True: ``tree``
    unchanged, no extra operation). A callable ``tree`` (a constructed field) is wrapped so
    that its outputs are NaN where ``ok`` is not."""
    if ok is True:
        return tree
    if callable(tree):
        return functools.wraps(tree)(lambda *a, **k: nan_unless(ok, tree(*a, **k)))

    ok = jnp.asarray(ok)

    def f(x):
        x = jnp.asarray(x)
        if not jnp.issubdtype(x.dtype, jnp.floating):
            return x
        # elementwise where the shapes agree (one bad pair of a batch is NaN, the rest
        # unchanged); otherwise the whole output
        return jnp.where(ok if ok.shape == x.shape else jnp.all(ok), x, jnp.nan)

    return jax.tree_util.tree_map(f, tree)


def check_output(name, value, interval, unit="", *, hint="", slack=1e-9):
    """Check a physical output (an efficiency, a probability, a concentration) before it
    is returned; concrete values only (traced values are returned unchanged).

    Args:
        name: the quantity, as the user reads it.
        value: a number or an array.
        interval: its physical range, e.g. ``"[0, 1]"``.
        unit: its unit, shown in the message.
        hint: what input takes the method outside its range, appended to the message.
        slack: round-off accepted beyond a finite bound (absolute, times max(1, |bound|)):
            an efficiency normalised by a sum of weights may come out 1 + 1e-16.

    Returns:
        ``value`` unchanged.

    Raises:
        ValueError: naming the quantity, its physical range and the value, plus ``hint``
            (what input took the method outside its range).
    """
    if is_traced(value):
        return value
    probe = value
    if value is not None and slack > 0:
        a = np.asarray(value)
        if a.dtype.kind in "fiu":
            iv = _interval(interval)
            a = a.astype(float)
            if math.isfinite(iv.lo):
                a = np.where((a < iv.lo) & (a >= iv.lo - slack * max(1.0, abs(iv.lo))), iv.lo, a)
            if math.isfinite(iv.hi):
                a = np.where((a > iv.hi) & (a <= iv.hi + slack * max(1.0, abs(iv.hi))), iv.hi, a)
            probe = a
    try:
        require_one(name, probe, interval, unit)
    except ValueError as e:
        raise ValueError(f"{e} ({hint})" if hint else str(e)) from None
    return value



def validated(**ranges):
    """Decorator: check the named arguments of a kernel against their intervals
    (``name="(0, inf)"`` or ``name=("(0, inf)", "m")``) on every call, with
    :func:`require` (a ValueError for concrete values), and turn the outputs into NaN
    where a traced argument is outside its interval (:func:`nan_unless`).

    Example::

        @validated(radius=("(0, inf]", "m"), hamaker="(-inf, inf)")
        def kernel(h, radius, hamaker): ...
    """
    table = {k: (v if isinstance(v, tuple) else (v, "")) for k, v in ranges.items()}

    def deco(f):
        sig = inspect.signature(f)
        missing = set(table) - set(sig.parameters)
        if missing:
            raise TypeError(f"{f.__name__} has no argument(s) {sorted(missing)}")

        @functools.wraps(f)
        def g(*args, **kwargs):
            b = sig.bind(*args, **kwargs)
            b.apply_defaults()
            ok = require(table, **{k: b.arguments[k] for k in table})
            return nan_unless(ok, f(*args, **kwargs))

        return g

    return deco
