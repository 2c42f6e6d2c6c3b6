"""safespec in Python: check specs, load verified artifacts, shield Gymnasium environments.

The native module ``safespec._native`` (Rust, pyo3) does the work; this package re-exports it.
``safespec.gym`` (needs ``gymnasium``) holds ``SpecEnv``, the ``Shield`` wrapper and the vector
form; ``safespec.ray`` (needs ``ray``) runs the sharded ``map`` as Ray tasks.
"""

import json as _json
from typing import Any, Dict, Optional

from safespec._native import Spec as _NativeSpec
from safespec._native import (
    ArtifactError,
    ContinuousModel,
    DiscreteModel,
    NothingSafeError,
    Runtime,
    SafespecError,
    SpecError,
    __version__,
    check,
)

__all__ = [
    "ArtifactError",
    "ContinuousModel",
    "DiscreteModel",
    "NothingSafeError",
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

    def classes(
        self,
        bound: Optional[float] = None,
        *,
        observations: Optional[str] = None,
        cells: Optional[int] = None,
        refinements: int = 1,
        mean_value: bool = False,
    ) -> Dict[str, Any]:
        """``safespec classes SPEC --format json``: for a discrete spec with ``--bound B``, for a
        continuous one (the invariance classes) with ``--observations F --cells N
        --refinements R --mean-value``."""
        obs = None if observations is None else str(observations)
        return _json.loads(self._native.classes_json(bound, obs, cells, refinements, mean_value))

    def compile(
        self,
        observations: Optional[str] = None,
        *,
        out: Optional[str] = None,
        bound: Optional[float] = None,
        cells: Optional[int] = None,
        max_cells: Optional[int] = None,
        table: str = "auto",
        classifier: Optional[str] = None,
        policy: Optional[str] = None,
    ) -> Dict[str, Any]:
        """``safespec compile SPEC --out OUT --format json`` (the same options): the CLI's JSON
        summary as a dict (``artifact``, ``content_sha256``, ``spec``, ``summary`` and, for
        discrete specs, ``bound``). The artifact is written atomically to ``out`` when given
        (``artifact`` is then ``out``); without ``out`` the dict's ``artifact`` is ``None`` and
        ``artifact_text`` holds the sealed JSON (``Runtime.from_text`` loads it). Raises
        ``NothingSafeError`` when nothing safe can be compiled (the CLI's exit 1)."""
        summary, text = self._native.compile_json(
            None if observations is None else str(observations),
            None if out is None else str(out),
            bound,
            cells,
            max_cells,
            table,
            None if classifier is None else str(classifier),
            None if policy is None else str(policy),
        )
        report = _json.loads(summary)
        if out is None:
            report["artifact_text"] = text
        return report

    def __repr__(self) -> str:
        return f"Spec({self.file!r})"
