"""safespec in Python: check specs, load verified artifacts, shield Gymnasium environments.

The native module ``safespec._native`` (Rust, pyo3) does the work; this package re-exports it.
``safespec.gym`` (needs ``gymnasium``) holds ``SpecEnv`` and the ``Shield`` wrapper.
"""

from safespec._native import (
    ArtifactError,
    DiscreteModel,
    Runtime,
    SafespecError,
    SpecError,
    __version__,
    check,
)

__all__ = [
    "ArtifactError",
    "DiscreteModel",
    "Runtime",
    "SafespecError",
    "SpecError",
    "__version__",
    "check",
]
