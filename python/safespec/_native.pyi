"""Type stubs of the native module ``safespec._native``."""

from typing import List, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

class Diagnostic(TypedDict):
    code: str
    severity: str
    message: str
    file: str
    line: int
    column: int
    label: str
    help: str

class SafespecError(Exception):
    """Base class of safespec's errors."""

    code: str
    message: str
    file: str
    line: Optional[int]
    column: Optional[int]

class SpecError(SafespecError):
    """A spec that cannot be read, checked or built."""

class ArtifactError(SafespecError):
    """An artifact the runtime's loader refused (format, version, hash, signature)."""

def check(path: str) -> List[Diagnostic]:
    """Check the spec at ``path``; its diagnostics (empty when clean)."""

_ArrayLike = npt.ArrayLike

class Runtime:
    """A loaded, integrity-checked artifact."""

    @staticmethod
    def load(path: str, trusted_key: Optional[str] = None, signature: Optional[str] = None) -> "Runtime": ...
    @property
    def path(self) -> str: ...
    @property
    def action_labels(self) -> List[str]: ...
    @property
    def state_names(self) -> List[str]: ...
    @property
    def action_names(self) -> List[str]: ...
    @property
    def content_sha256(self) -> str: ...
    @property
    def shield(self) -> Optional[Tuple[str, float, float]]: ...
    def is_safe(self, states: _ArrayLike, actions: _ArrayLike) -> npt.NDArray[np.bool_]: ...
    def nearest_safe(self, states: _ArrayLike, actions: _ArrayLike) -> npt.NDArray[np.float64]: ...
    def action_mask(self, states: _ArrayLike) -> npt.NDArray[np.bool_]: ...
    def safe_actions(self, state: Sequence[float]) -> Union[List[int], List[Tuple[float, float]]]: ...

class DiscreteModel:
    """The explicit MDP of a discrete spec."""

    @staticmethod
    def load(path: str) -> "DiscreteModel": ...
    @property
    def file(self) -> str: ...
    @property
    def num_states(self) -> int: ...
    @property
    def action_labels(self) -> List[str]: ...
    @property
    def state_names(self) -> List[str]: ...
    @property
    def state_bounds(self) -> List[Tuple[int, int]]: ...
    @property
    def initial_states(self) -> List[int]: ...
    def values(self, s: int) -> List[int]: ...
    def index_of(self, values: Sequence[int]) -> Optional[int]: ...
    def is_unsafe(self, s: int) -> bool: ...
    def is_goal(self, s: int) -> bool: ...
    def enabled_actions(self, s: int) -> List[int]: ...
    def successors(self, s: int, action: Optional[int]) -> List[List[Tuple[int, float]]]: ...
    def choices(self, s: int) -> List[Tuple[Optional[int], List[Tuple[int, float]]]]: ...
