"""Type stubs of pamsnake (docstrings in pamsnake/__init__.py)."""

from os import PathLike
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

from ._errors import ConfigError as ConfigError

__version__: str

_Path = Union[str, PathLike[str]]
_Value = Union[float, int, str]

class Scenario:
    """A complete design: the model of docs/model.md with its simulation settings.

    ``Scenario(overrides=None, **kwargs)``: the defaults (the paper's two-link
    module) with keys set as in scenario files, ``section.key`` or a key name
    unique across sections: ``Scenario({"robot.h1_mm": 100.0})``,
    ``Scenario(h1_mm=100.0, links=4)``. Bad keys or values raise ConfigError
    with the message ``--set`` gives.
    """

    def __init__(self, overrides: Optional[Mapping[str, _Value]] = None, **kwargs: _Value) -> None: ...
    @staticmethod
    def from_toml(path: _Path, overrides: Optional[Mapping[str, _Value]] = None, **kwargs: _Value) -> Scenario:
        """A scenario file (TOML, the paper's units), then the overrides."""
    def replace(self, overrides: Optional[Mapping[str, _Value]] = None, **kwargs: _Value) -> Scenario:
        """A copy with more keys set."""
    def to_toml(self) -> str:
        """Every key's value as a complete scenario file."""
    def get(self, key: str) -> _Value:
        """One key's value in its file unit (int for counts, str for names and "auto")."""
    def to_dict(self) -> Dict[str, _Value]:
        """Every key as ``section.key`` → value, in the files' order."""
    def overrides(self) -> Dict[str, _Value]:
        """The keys set on top of the defaults (file and overrides), in order."""
    @property
    def warnings(self) -> List[str]:
        """The plausibility warnings the command line prints for this scenario."""
    @property
    def links(self) -> int: ...

def keys() -> List[str]: ...
def outcome_columns() -> List[str]: ...
def describe_backend(
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    lanes: Union[int, str, None] = None,
) -> str: ...
def evaluate(
    designs: Mapping[str, Union[Sequence[Any], npt.ArrayLike]] | Any,
    scenario: Union[Scenario, _Path, Mapping[str, _Value], None] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    *,
    lanes: Union[int, str, None] = None,
    derive_h2: bool = False,
    invalid: str = "raise",
    chunk: Optional[int] = None,
) -> Dict[str, np.ndarray]: ...
def simulate(scenario: Union[Scenario, _Path, Mapping[str, _Value], None] = None, every: int = 100) -> Dict[str, np.ndarray]: ...
def optimize(
    study: Optional[_Path] = None,
    *,
    out: Optional[_Path] = None,
    overrides: Union[Mapping[str, _Value], Sequence[str], str, None] = None,
    resume: bool = False,
    force: bool = False,
    seed: Optional[int] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    lanes: Union[int, str, None] = None,
    quiet: bool = False,
) -> Dict[str, Any]: ...
def sweep(
    study: _Path,
    *,
    out: Optional[_Path] = None,
    overrides: Union[Mapping[str, _Value], Sequence[str], str, None] = None,
    resume: bool = False,
    force: bool = False,
    shard: Optional[str] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    lanes: Union[int, str, None] = None,
) -> Dict[str, Any]: ...

def fit(
    study: _Path,
    *,
    out: Optional[_Path] = None,
    overrides: Union[Mapping[str, _Value], Sequence[str], str, None] = None,
    force: bool = False,
    quiet: bool = False,
) -> Dict[str, Any]: ...

def sensitivity(
    run: _Path,
    *,
    metrics: Optional[Sequence[str]] = None,
    resamples: int = 1000,
    max_failed: float = 0.05,
) -> Dict[str, Any]: ...
