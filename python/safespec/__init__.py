"""safespec in Python: check specs, load verified artifacts, shield Gymnasium environments.

The native module ``safespec._native`` (Rust, pyo3) does the work; this package re-exports it.
``safespec.gym`` (needs ``gymnasium``) holds ``SpecEnv`` and the ``Shield`` wrapper.
"""

import json as _json
from typing import Any, Dict, Optional

from safespec._native import Spec as _NativeSpec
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
    "Spec",
    "SpecError",
    "__version__",
    "check",
]


class Spec:
    """A checked spec and the pipeline's reports, as ``safespec … --format json`` prints them."""

    def __init__(self, native: _NativeSpec) -> None:
        self._native = native

    @staticmethod
    def load(path: str) -> "Spec":
        """Read and check the spec at ``path`` (``SpecError`` when it has errors)."""
        return Spec(_NativeSpec.load(str(path)))

    @property
    def file(self) -> str:
        """The spec file."""
        return self._native.file

    @property
    def is_discrete(self) -> bool:
        """Is this a discrete spec?"""
        return self._native.is_discrete

    def verify(self) -> Dict[str, Any]:
        """``safespec verify SPEC --format json`` (discrete specs)."""
        return _json.loads(self._native.verify_json())

    def classes(self, bound: Optional[float] = None) -> Dict[str, Any]:
        """``safespec classes SPEC --format json [--bound B]`` (discrete specs)."""
        return _json.loads(self._native.classes_json(bound))

    def __repr__(self) -> str:
        return f"Spec({self.file!r})"
