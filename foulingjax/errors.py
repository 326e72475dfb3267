"""The package's exceptions (importable without JAX)."""

__all__ = ["StabilityError"]


class StabilityError(ValueError):
    """A time step (or another numerical parameter) outside the stability limit of the
    method that would use it: the message names the parameter, the limit and the value
    given. A subclass of ValueError, so input validation catches it too."""
