"""jax-md's ``partition`` and ``space`` modules, imported without running jax-md's
package ``__init__``.

Why: ``jax_md/__init__.py`` imports every submodule. ``rigid_body`` evaluates ~120
eager jnp operations at import time (each one an XLA compilation), and ``nn`` pulls in
e3nn_jax and scipy.signal. On a 2-core CPU that is 6.7 s of the 8.6 s that
``import jax_md`` takes, for modules the DEM engine never uses. Every process that runs
a DEM scene paid it: a ``foulingjax run pore-clogging`` that only reports a bad option,
each test worker, each notebook kernel.

How: if jax_md is already imported, it is used as is. Otherwise a package module for
``jax_md`` is registered with the real package's search path, and only the two
submodules (and their own imports: util, dataclasses) are loaded. Any other
submodule still works when asked for later: ``import jax_md; jax_md.energy`` or
``from jax_md import energy`` imports it then (PEP 562 module ``__getattr__``), so
user code that uses the rest of jax-md is not affected.
"""

import importlib
import importlib.util
import sys
import types


def _lazy_package():
    spec = importlib.util.find_spec("jax_md")
    if spec is None or spec.submodule_search_locations is None:
        raise ImportError("foulingjax.dem needs jax-md (pip install jax-md)")
    pkg = types.ModuleType("jax_md")
    pkg.__spec__ = spec
    pkg.__file__ = spec.origin
    pkg.__path__ = list(spec.submodule_search_locations)
    pkg.__package__ = "jax_md"

    def __getattr__(name):
        if name.startswith("__"):
            raise AttributeError(name)
        try:
            return importlib.import_module(f"jax_md.{name}")
        except ModuleNotFoundError as e:
            raise AttributeError(f"module 'jax_md' has no attribute {name!r}") from e

    pkg.__getattr__ = __getattr__
    return pkg


if "jax_md" not in sys.modules:
    sys.modules["jax_md"] = _lazy_package()

partition = importlib.import_module("jax_md.partition")
space = importlib.import_module("jax_md.space")

__all__ = ["partition", "space"]
