"""Scenes declared once: dataclass fields that carry their unit, allowed range, help
text and whether they are static (they set array shapes or the program, so changing
them recompiles) or traced (they enter the computation as numbers).

From one declaration come the input validation (:func:`validate`, a ValueError naming
the parameter, its allowed range with unit and the value given, before anything
compiles), the command-line options with units in ``--help``
(:func:`add_arguments` / :func:`from_args`), TOML scene files (:func:`from_mapping`,
unknown keys refused) and the parameter tables of the documentation (:func:`table`).

Example::

    @dataclass(frozen=True)
    class Scene:
        velocity: float = param(1e-3, unit="m/s", range="(0, 10]", help="mean velocity")
        particles: int = param(100, range="[1, 20000]", static=True, help="buffer size")
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import types
import typing
from typing import Any, get_type_hints

__all__ = ["param", "Interval", "fields_of", "validate", "check_value", "add_arguments", "from_args", "from_mapping",
           "from_sources", "table"]


class Interval:
    """An interval written as in mathematics, ``"(0, 0.4]"``, ``"[1, inf)"``; ``contains``
    tests a number (NaN is in no interval)."""

    _re = re.compile(r"^\s*([\(\[])\s*([^,]+?)\s*,\s*([^,]+?)\s*([\)\]])\s*$")

    def __init__(self, text):
        m = self._re.match(text)
        if not m:
            raise ValueError(f"not an interval: {text!r} (write e.g. '(0, 1]')")
        self.text = text.strip()
        self.lo_closed, self.hi_closed = m.group(1) == "[", m.group(4) == "]"
        self.lo, self.hi = float(m.group(2)), float(m.group(3))

    def contains(self, v):
        """Whether the number ``v`` lies in the interval (False for NaN, bools and
        non-numbers)."""
        if not (isinstance(v, (int, float)) and not isinstance(v, bool)) or math.isnan(v):
            return False
        lo_ok = v >= self.lo if self.lo_closed else v > self.lo
        hi_ok = v <= self.hi if self.hi_closed else v < self.hi
        return lo_ok and hi_ok

    def __str__(self):
        return self.text


def param(default, *, unit="", range=None, choices=None, help="", static=False, cli=None, aliases=(), metavar=None):
    """A declared scene field.

    Args:
        default: the default value (its type must match the annotation).
        unit: the unit as users write it ("m", "m/s", "mM", "a" for particle radii,
            "" for dimensionless).
        range: the allowed interval, e.g. ``"(0, 0.4]"`` (numbers only).
        choices: the allowed values (strings or numbers).
        help: one line for ``--help`` and the docs.
        static: True where the value shapes the compiled program (buffer sizes, step
            counts, switches); False where it is a traced number.
        cli: the option name if not ``--`` + the field name with dashes; ``False`` keeps
            the field off the command line.
        aliases: further option names for the same field.
    """
    meta = {"unit": unit, "range": Interval(range) if range else None, "choices": tuple(choices) if choices else None,
            "help": help, "static": bool(static), "cli": cli, "aliases": tuple(aliases), "metavar": metavar}
    return dataclasses.field(default=default, metadata={"declare": meta})


def _split_optional(typ):
    """(base type, optional) of an annotation such as ``float | None``."""
    if isinstance(typ, types.UnionType) or typing.get_origin(typ) is typing.Union:
        args = [t for t in typing.get_args(typ) if t is not type(None)]
        return (args[0] if len(args) == 1 else Any), True
    return typ, False


def fields_of(cls):
    """[(name, type, default, metadata)] of the declared fields of a scene class. The
    type is the base type (``float``, ``int``, ``bool``, ``str`` or ``tuple``, a tuple
    of numbers); ``metadata["optional"]`` is True where None is allowed."""
    hints = get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        meta = f.metadata.get("declare")
        if meta is not None:
            typ, optional = _split_optional(hints[f.name])
            out.append((f.name, typ, f.default, dict(meta, optional=optional)))
    return out


def _describe(meta, typ):
    parts = []
    if meta["range"] is not None:
        parts.append(f"in {meta['range']}" + (f" {meta['unit']}" if meta["unit"] else ""))
    elif meta["unit"]:
        parts.append(meta["unit"])
    if meta["choices"] is not None:
        parts.append("one of " + ", ".join(str(c) for c in meta["choices"]))
    if typ is int:
        parts.insert(0, "an integer")
    if typ is tuple:
        parts.insert(0, "one or more numbers" + (" each" if parts else ""))
    if typ is bool:
        parts.append("true or false")
    text = " ".join(parts) if parts else "a value"
    return text + (" (or None)" if meta.get("optional") else "")


def check_value(name, value, typ, meta):
    """Raise ValueError unless ``value`` is of the declared type and inside the range."""
    if value is None and meta.get("optional"):
        return
    if typ is tuple:
        ok = isinstance(value, (tuple, list)) and len(value) > 0 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and (meta["range"] is None or meta["range"].contains(v)) for v in value)
        if not ok:
            raise ValueError(f"{name} must be {_describe(meta, typ)}; got {value!r}")
        return
    if typ is bool:
        ok = isinstance(value, bool)
    elif typ is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif typ is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    elif typ is str:
        ok = isinstance(value, str)
    else:
        ok = True
    if ok and meta["range"] is not None:
        ok = meta["range"].contains(value)
    if ok and meta["choices"] is not None:
        ok = value in meta["choices"]
    if not ok:
        raise ValueError(f"{name} must be {_describe(meta, typ)}; got {value!r}")


def validate(obj):
    """Check every declared field of a scene instance; returns it. Raises ValueError
    naming the first field out of its type or range, its range and the value given."""
    for name, typ, _, meta in fields_of(type(obj)):
        check_value(name, getattr(obj, name), typ, meta)
    return obj


def _option(name, meta):
    if meta["cli"] is False:
        return None
    return meta["cli"] or "--" + name.replace("_", "-")


def add_arguments(parser, cls, exclude=()):
    """Add one option per declared field of ``cls`` to an argparse parser. The help
    text shows the unit, the allowed range and the default; every option defaults to
    None so that :func:`from_args` knows what the user gave."""
    for name, typ, default, meta in fields_of(cls):
        opt = _option(name, meta)
        if opt is None or name in exclude:
            continue
        unit = f", {meta['unit']}" if meta["unit"] else ""
        allowed = ""
        if meta["range"] is not None:
            allowed = f"; allowed {meta['range']}"
        elif meta["choices"] is not None:
            allowed = "; one of " + ", ".join(map(str, meta["choices"]))
        if typ is int:
            allowed += ", an integer"
        if typ is tuple:
            allowed += "; one value or a comma list"
        text = f"{meta['help']}{unit} (default {default}{allowed})".replace("%", "%%")
        names = (opt,) + meta["aliases"]
        if typ is bool:
            parser.add_argument(*names, dest=name, action=argparse.BooleanOptionalAction, default=None, help=text)
        else:
            parser.add_argument(*names, dest=name, type=_converter(opt, typ), default=None,
                                metavar=meta["metavar"] or name.upper(), help=text)
    return parser


def _converter(opt, typ):
    def conv(text):
        try:
            if typ is tuple:
                return tuple(float(x) for x in text.split(","))
            if typ is int:
                v = float(text)
                if not v.is_integer():
                    raise ValueError
                return int(v)
            return typ(text)
        except ValueError:
            kind = {int: "an integer", float: "a number", tuple: "a number or a comma list of numbers"}.get(
                typ, typ.__name__)
            raise argparse.ArgumentTypeError(f"{opt} must be {kind}; got {text!r}") from None
    conv.__name__ = typ.__name__
    return conv


def from_args(cls, args, **overrides):
    """An instance of ``cls`` from parsed arguments (options not given keep the
    declared defaults), validated."""
    kw = {name: getattr(args, name) for name, *_ in fields_of(cls)
          if getattr(args, name, None) is not None}
    kw.update(overrides)
    return validate(cls(**kw))


def from_sources(cls, mapping=None, args=None, label="scene"):
    """An instance of ``cls`` from a mapping (a TOML scene file, may be None) overridden
    by every option given on the command line (``args``), validated; unknown keys in the
    mapping are refused."""
    kw = dict(mapping or {})
    known = {name for name, *_ in fields_of(cls)}
    unknown = sorted(set(kw) - known)
    if unknown:
        raise ValueError(f"{label}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    if args is not None:
        kw.update({name: getattr(args, name) for name in known if getattr(args, name, None) is not None})
    for name, typ, _, _ in fields_of(cls):
        if typ is tuple and isinstance(kw.get(name), (int, float)) and not isinstance(kw.get(name), bool):
            kw[name] = (kw[name],)
        elif typ is tuple and isinstance(kw.get(name), list):
            kw[name] = tuple(kw[name])
    obj = cls(**kw)
    check = getattr(obj, "validate", None)
    return check() if callable(check) else validate(obj)


def from_mapping(cls, mapping, label="scene"):
    """An instance of ``cls`` from a mapping (a TOML table): unknown keys are refused
    with the list of known ones; values are validated."""
    known = {name for name, *_ in fields_of(cls)}
    unknown = sorted(set(mapping) - known)
    if unknown:
        raise ValueError(f"{label}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return validate(cls(**dict(mapping)))


def table(cls):
    """The declaration as a Markdown table (name, unit, default, range, static, help)."""
    rows = ["| parameter | unit | default | allowed | static | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    for name, typ, default, meta in fields_of(cls):
        allowed = str(meta["range"] or "") or (", ".join(map(str, meta["choices"])) if meta["choices"] else "")
        rows.append(f"| `{name}` | {meta['unit']} | {default} | {allowed} | {'yes' if meta['static'] else ''} "
                    f"| {meta['help']} |")
    return "\n".join(rows)


def default_of(cls, name) -> Any:
    """The declared default of one field."""
    return {n: d for n, _, d, _ in fields_of(cls)}[name]
