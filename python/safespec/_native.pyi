"""Type stubs of the native module ``safespec._native``."""

from typing import Dict, List, Optional, Sequence, Tuple, TypedDict, Union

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

class NothingSafeError(SafespecError):
    """Nothing safe to compile (no shield meets the bound, an empty invariant set)."""

def check(path: str) -> List[Diagnostic]:
    """Check the spec at ``path``; its diagnostics (empty when clean)."""

_ArrayLike = npt.ArrayLike

class Runtime:
    """A loaded, integrity-checked artifact."""

    @staticmethod
    def load(path: str, trusted_key: Optional[str] = None, signature: Optional[str] = None) -> "Runtime": ...
    @staticmethod
    def from_text(text: str, name: str = "<artifact>") -> "Runtime": ...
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

class Spec:
    """A checked spec (the package's ``safespec.Spec`` wraps it with dict reports)."""

    @staticmethod
    def load(path: str) -> "Spec": ...
    @property
    def file(self) -> str: ...
    @property
    def is_discrete(self) -> bool: ...
    def verify_json(self) -> str: ...
    def classes_json(
        self,
        bound: Optional[float] = None,
        observations: Optional[str] = None,
        cells: Optional[int] = None,
        refinements: int = 1,
        mean_value: bool = False,
    ) -> str: ...
    def compile_json(
        self,
        observations: Optional[str] = None,
        out: Optional[str] = None,
        bound: Optional[float] = None,
        cells: Optional[int] = None,
        max_cells: Optional[int] = None,
        table: str = "auto",
        classifier: Optional[str] = None,
        policy: Optional[str] = None,
    ) -> Tuple[str, str]: ...

class ContinuousModel:
    """A continuous spec's expression dynamics, playing fixed parameter values."""

    @staticmethod
    def load(path: str, params: Optional[Sequence[float]] = None) -> "ContinuousModel": ...
    @property
    def file(self) -> str: ...
    @property
    def state_names(self) -> List[str]: ...
    @property
    def state_bounds(self) -> List[Tuple[float, float]]: ...
    @property
    def action_names(self) -> List[str]: ...
    @property
    def action_bounds(self) -> List[Tuple[float, float]]: ...
    @property
    def param_names(self) -> List[str]: ...
    @property
    def param_bounds(self) -> List[Tuple[float, float]]: ...
    @property
    def params(self) -> List[float]: ...
    def start_states(self) -> List[List[float]]: ...
    def is_unsafe(self, state: Sequence[float]) -> bool: ...
    def is_goal(self, state: Sequence[float]) -> bool: ...
    def step(self, state: Sequence[float], action: Sequence[float]) -> Tuple[List[float], float, Optional[str]]: ...
    def step_batch(
        self, states: _ArrayLike, actions: _ArrayLike, params: Optional[_ArrayLike] = None
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...

def map_shard(
    path: str, grid: Tuple[int, int], index: int, count: int, use_true: bool = False, threads: Optional[int] = None
) -> str:
    """Shard ``index``/``count`` of a physics scene's map: the shard document (JSON)."""

def map_render(
    path: str,
    grid: Tuple[int, int],
    use_true: bool = False,
    threads: Optional[int] = None,
    shards: Optional[Sequence[str]] = None,
) -> Dict[str, str]:
    """The map's ``summary``, ``csv``, ``json`` and ``svg`` texts (merged from ``shards`` if given)."""
