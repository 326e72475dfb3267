"""Command-line fuzzer for maintainers: every option of every ``foulingjax`` command is
given out-of-range, wrong-type, empty, NaN and infinite values, and every positional
file argument missing, empty, a folder and garbage files. Each case must end, within a
time limit, either refused (exit status 2 and a one-line message on stderr, no
traceback) or accepted (the value is a valid one, and the command started or finished).

A case fails when the command
- raises an exception out of :func:`foulingjax.cli.main` (a traceback);
- refuses with a message of more than one line, or with none;
- accepts a value that is never valid for a numeric option: NaN, an infinity, the empty
  string, a word, or a number outside the option's declared range (``allowed ...`` in
  its ``--help``).

A value that may be valid and is accepted starts the real computation; the fuzzer lets
it run for ``--time-limit`` seconds and then stops it (that case counts as accepted).
The cases run in one process, in a temporary working directory (no file is written
elsewhere).

Usage::

    python -m foulingjax.tools.fuzz                   # every command
    python -m foulingjax.tools.fuzz --commands dlvo,run/column --time-limit 2 --json
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import re
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

__all__ = ["commands", "cases", "run_case", "fuzz", "main"]

#: Values given to every option that takes one.
NUMERIC_VALUES = ("nan", "inf", "-inf", "", "abc", "1e300", "-1e300", "-1", "0", "0.5,abc")
TEXT_VALUES = ("", "nan", "-1", "/nonexistent-folder/x.h5")
#: Values no numeric option may accept.
NEVER_VALID = {"nan", "inf", "-inf", "", "abc", "1e300", "-1e300", "0.5,abc"}

_ALLOWED = re.compile(r"allowed ([\(\[][^;\]\)]*[\)\]])")


class _TimeLimit(BaseException):
    """Raised by the alarm inside a case that ran past the time limit."""


#: Functions the alarm must not interrupt: an exception raised there is dropped.
_CALLBACKS = {"_xla_gc_callback", "remove", "__del__", "_remove_dead_weakref"}
#: Modules the alarm must not interrupt anywhere on the stack: JAX's persistent
#: compilation cache writes an entry in place (open, then write), so an exception
#: between the two leaves an empty or truncated executable that every later run of the
#: same program in any process would load and fail on.
_NO_INTERRUPT_FILES = ("lru_cache.py", "compilation_cache.py")


def _must_not_interrupt(frame):
    """Whether the alarm arrived inside a callback or a compilation-cache write."""
    if frame is None:
        return False
    code = frame.f_code
    if code.co_name in _CALLBACKS or "weakref" in code.co_filename:
        return True
    while frame is not None:
        if frame.f_code.co_filename.endswith(_NO_INTERRUPT_FILES):
            return True
        frame = frame.f_back
    return False


def commands():
    """The command paths of the parser and their argparse sub-parsers, e.g.
    ``(("run", "column"), parser)``."""
    from ..cli import build_parser

    def walk(parser, prefix):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            yield tuple(prefix), parser
            return
        for name, sp in subs[0].choices.items():
            yield from walk(sp, prefix + [name])

    return list(walk(build_parser(), []))


def _numeric(action):
    return getattr(action.type, "__name__", None) in ("float", "int", "tuple") or action.type in (float, int)


def _declared_range(action):
    from ..declare import Interval
    m = _ALLOWED.search(action.help or "")
    return Interval(m.group(1)) if m else None


def _garbage_files(folder):
    folder = Path(folder)
    (folder / "empty.toml").write_text("")
    (folder / "garbage.toml").write_text("this is [not toml\n")
    (folder / "garbage.h5").write_bytes(b"\x00not an hdf5 file\x01" * 8)
    (folder / "garbage.csv").write_text("a,b\n1,2,3\n")
    (folder / "adir").mkdir(exist_ok=True)
    return [str(folder / n) for n in ("missing.toml", "empty.toml", "garbage.toml", "garbage.h5", "garbage.csv",
                                      "adir")]


def _base(path, folder):
    """The arguments a command needs besides the fuzzed one (positionals), or None."""
    if path == ("fit",):
        return ["--demo"]
    if path == ("predict",):
        return [str(Path(folder) / "garbage.h5"), str(Path(folder) / "garbage.csv")]
    return []


def cases(select=None, folder="."):
    """Every fuzz case: dicts with ``argv``, ``option``, ``value``, ``numeric`` and the
    option's declared ``range`` (or None)."""
    files = _garbage_files(folder)
    out = []
    for path, parser in commands():
        name = "/".join(path)
        if select and not any(name == s or name.startswith(s + "/") for s in select):
            continue
        base = _base(path, folder)
        for a in parser._actions:
            if not a.option_strings or a.nargs == 0 or isinstance(a, argparse._HelpAction):
                continue
            if isinstance(a, argparse.BooleanOptionalAction):
                continue
            numeric = _numeric(a)
            rng = _declared_range(a)
            for v in NUMERIC_VALUES if numeric else TEXT_VALUES:
                opt = a.option_strings[-1] if a.option_strings[-1].startswith("--") else a.option_strings[0]
                out.append({"command": name, "argv": list(path) + base + [f"{opt}={v}"], "option": opt, "value": v,
                            "numeric": numeric, "range": str(rng) if rng else None})
        # positional files: missing, empty, garbage, a folder
        pos = [a for a in parser._actions if not a.option_strings and not isinstance(a, argparse._SubParsersAction)]
        if pos:
            for f in files:
                argv = list(path) + [f] * len(pos)
                out.append({"command": name, "argv": argv, "option": pos[0].dest, "value": Path(f).name,
                            "numeric": False, "range": None, "positional": True})
    return out


def _never_valid(case):
    if not case["numeric"]:
        return case.get("positional", False)
    v = case["value"]
    if v in NEVER_VALID:
        return True
    if case["range"]:
        from ..declare import Interval
        return not Interval(case["range"]).contains(float(v))
    return False


def run_case(case, time_limit=5.0):
    """Run one case in this process. Returns the case with ``outcome`` (``refused``,
    ``accepted``, ``running`` (stopped at the time limit), ``traceback``), ``rc``,
    ``stderr`` (first lines), ``seconds`` and ``ok``."""
    from ..cli import main

    err, out = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()

    armed = [True]

    def alarm(signum, frame):
        if not armed[0]:  # the case has ended
            return
        if _must_not_interrupt(frame):
            # an exception raised inside a garbage-collection or weakref callback is
            # reported and dropped by Python, one inside a cache write corrupts the
            # cache: try again just after it
            signal.setitimer(signal.ITIMER_REAL, 0.05)
            return
        armed[0] = False
        raise _TimeLimit()

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, time_limit)
    rc, outcome, tb = None, None, ""
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(case["argv"])
        outcome = "refused" if rc == 2 else "accepted"
    except _TimeLimit:
        outcome = "running"
    except SystemExit as e:  # argparse --help or an explicit exit
        rc = e.code
        outcome = "refused" if rc == 2 else "accepted"
    except BaseException:  # noqa: BLE001 - a traceback is what the fuzzer looks for
        outcome, tb = "traceback", traceback.format_exc(limit=4)
    finally:
        armed[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    r = dict(case, outcome=outcome, rc=rc, seconds=round(time.perf_counter() - t0, 3))
    if outcome == "traceback":
        # the exception's own line: JAX appends a note on its frame filtering after it
        lines_tb = [ln for ln in tb.splitlines() if ln.strip() and not ln.startswith((" ", "For simplicity"))]
        r["ok"], r["why"], r["stderr"] = False, "traceback", lines_tb[-1:]
    elif outcome == "refused":
        r["stderr"] = lines[:3]
        r["ok"] = len(lines) == 1 and "Traceback" not in err.getvalue()
        if not r["ok"]:
            r["why"] = "refusal not one line" if lines else "refused without a message"
    else:
        r["stderr"] = lines[-2:]
        bad = _never_valid(case)
        r["ok"] = not bad
        if bad:
            r["why"] = f"accepted an invalid value ({outcome})"
    return r


def fuzz(select=None, time_limit=5.0, progress=None):
    """Run every case (or the commands in ``select``) in a temporary working folder.

    Returns:
        ``{"cases": [...], "failures": [...], "counts": {...}, "wall_time_s": s}``.
    """
    t0 = time.perf_counter()
    here = os.getcwd()
    results = []
    with tempfile.TemporaryDirectory(prefix="foulingjax-fuzz-") as tmp:
        os.chdir(tmp)
        try:
            for i, c in enumerate(cases(select, tmp)):
                r = run_case(c, time_limit)
                results.append(r)
                if progress:
                    progress(i, r)
        finally:
            os.chdir(here)
    counts = {}
    for r in results:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    return {"cases": results, "failures": [r for r in results if not r["ok"]], "counts": counts,
            "time_limit_s": time_limit, "wall_time_s": round(time.perf_counter() - t0, 1)}


def main(argv=None):
    """``python -m foulingjax.tools.fuzz``: exit status 0 when every case passes, 1 otherwise."""
    ap = argparse.ArgumentParser(prog="python -m foulingjax.tools.fuzz", description=__doc__.split("\n\n")[0])
    ap.add_argument("--commands", default="", help="comma list of command paths (dlvo, run/column, bench); "
                    "default every command")
    ap.add_argument("--time-limit", type=float, default=5.0, help="seconds a case may run (default 5)")
    ap.add_argument("--json", action="store_true", help="print the whole report as JSON")
    a = ap.parse_args(argv)
    if not (a.time_limit > 0 and math.isfinite(a.time_limit)):
        ap.error(f"--time-limit must be a positive number of seconds; got {a.time_limit}")
    select = [s for s in a.commands.split(",") if s] or None

    def progress(i, r):
        if not r["ok"]:
            print(f"FAIL {' '.join(r['argv'])}: {r['why']}: {' | '.join(r.get('stderr') or [])}", file=sys.stderr,
                  flush=True)

    rep = fuzz(select, a.time_limit, progress)
    if a.json:
        print(json.dumps(rep))
    else:
        print(f"{len(rep['cases'])} cases in {rep['wall_time_s']} s: "
              + ", ".join(f"{k} {v}" for k, v in sorted(rep["counts"].items()))
              + f"; {len(rep['failures'])} failures")
    return 0 if not rep["failures"] else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
