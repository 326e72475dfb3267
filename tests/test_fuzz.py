"""The command-line fuzzer (foulingjax.tools.fuzz): every option of every command given
NaN, infinities, empty strings, words and out-of-range numbers, and every positional
file missing, empty, garbage or a folder, must be refused in one line (exit status 2,
no traceback) or accepted only where the value is valid. The whole run is marked
``fuzz`` (about ten minutes; CI runs it); a small version runs by default."""

import pytest

from foulingjax.tools import fuzz


def test_fuzzer_detects_what_it_must():
    # the classification itself: a traceback, a multi-line refusal and an accepted NaN
    # are failures; a one-line refusal passes
    ok = {"argv": ["dlvo", "--radius=nan"], "option": "--radius", "value": "nan", "numeric": True, "range": "(0, 1e-3]"}
    r = fuzz.run_case(ok, time_limit=30)
    assert r["outcome"] == "refused" and r["ok"], r
    assert fuzz._never_valid({"numeric": True, "value": "2", "range": "(0, 1]"})
    assert not fuzz._never_valid({"numeric": True, "value": "0.5", "range": "(0, 1]"})
    assert fuzz._never_valid({"numeric": True, "value": "nan", "range": None})


def test_time_limit_waits_for_a_compilation_cache_write_to_end():
    # an exception between JAX's cache opening an entry and writing it leaves an empty
    # executable that every later process loads: the alarm must be deferred anywhere
    # below such a write on the stack, and only there
    import sys

    ns = {}
    exec(compile("import sys\ndef put(f):\n    return f()\n", "/x/jax/_src/lru_cache.py", "exec"), ns)
    assert fuzz._must_not_interrupt(ns["put"](lambda: sys._getframe()))
    assert not fuzz._must_not_interrupt(sys._getframe())


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_small_fuzz_of_dlvo_and_predict():
    rep = fuzz.fuzz(["dlvo", "predict"], time_limit=3.0)
    assert len(rep["cases"]) > 150
    assert rep["failures"] == [], rep["failures"][:5]


# the time limit is a SIGALRM; where it lands inside a garbage-collection callback Python
# reports the exception as unraisable and the fuzzer fires the alarm again
@pytest.mark.fuzz
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_fuzz_every_command():
    import jax

    # the commands as users run them: the suite's strict rank promotion (conftest) is a
    # check of the kernels' own code, not of the command line
    with jax.numpy_rank_promotion("allow"):
        rep = fuzz.fuzz(None, time_limit=3.0)
    assert len(rep["cases"]) > 2000
    assert rep["failures"] == [], [(" ".join(r["argv"]), r.get("why"), r.get("stderr")) for r in rep["failures"]]
