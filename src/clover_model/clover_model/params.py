"""Model parameters: the paper's symbols as a frozen dataclass, loaded from YAML and validated."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from clover_msgs_py.share import share_file

from .errors import ParameterError

CONFIG_NAME = 'demonstrator.yaml'
DYADS = 3  # the robot has three dyads and three bands; Params are per dyad

# name -> (unit, lower bound, lower bound inclusive?, upper bound or None)
_BOUNDS: dict[str, tuple[str, float, bool, float | None]] = {
    'a': ('m', 0.0, False, None),
    'c': ('m', 0.0, True, None),
    'g': ('m/s^2', 0.0, False, None),
    'I1': ('kg m^2', 0.0, True, None),
    'I2': ('kg m^2', 0.0, True, None),
    'l0': ('m', 0.0, False, None),
    'm1': ('kg', 0.0, True, None),
    'm2': ('kg', 0.0, True, None),
    'm3': ('kg', 0.0, True, None),
    'm4': ('kg', 0.0, True, None),
    'm5': ('kg', 0.0, True, None),
    'p': ('m', 0.0, True, None),
    'q': ('m', 0.0, True, None),
    'A0': ('m^2', 0.0, False, None),
    'C1': ('Pa', 0.0, True, None),
    'C2': ('Pa', 0.0, True, None),
    'mu_c': ('N m', 0.0, True, None),
    'theta0': ('rad', -math.pi / 2, False, math.pi / 2),
}


@dataclass(frozen=True)
class Params:
    """One dyad of the CLOVER linkage (paper's Table_proto/Table_theraband), SI units."""

    a: float
    c: float
    g: float
    I1: float
    I2: float
    l0: float
    m1: float
    m2: float
    m3: float
    m4: float
    m5: float
    p: float
    q: float
    A0: float
    C1: float
    C2: float
    mu_c: float
    theta0: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            object.__setattr__(self, f.name, _check(f.name, value))
        if self.m2 + self.m3 + self.m4 + self.m5 <= 0:
            raise ParameterError('the moving masses m2+m3+m4+m5 must not all be zero')
        if self.C1 + self.C2 <= 0:
            raise ParameterError('C1 and C2 must not both be zero (the band would store no energy)')

    def replace(self, **changes: Any) -> 'Params':
        """A copy with some values changed, validated like a loaded set."""
        unknown = sorted(set(changes) - set(names()))
        if unknown:
            raise ParameterError(f'unknown parameter {unknown[0]!r}; known: {", ".join(names())}')
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """The values as a plain dict keyed by the paper's symbols."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def names() -> tuple[str, ...]:
    """The parameter names (paper's symbols) in file order."""
    return tuple(f.name for f in fields(Params))


def unit(name: str) -> str:
    """The SI unit of one parameter."""
    return _BOUNDS[name][0]


def _check(name: str, value: Any) -> float:
    """Validate one value: a finite real number inside the parameter's physical range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'parameter {name} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'parameter {name} must be finite, got {value}')
    _unit, lo, lo_incl, hi = _BOUNDS[name]
    if value < lo or (value == lo and not lo_incl) or (hi is not None and value >= hi):
        rng = f'{"[" if lo_incl else "("}{lo:g}, {hi:g})' if hi is not None else \
            (f'>= {lo:g}' if lo_incl else f'> {lo:g}')
        raise ParameterError(f'parameter {name} = {value:g} {_unit} is out of range (must be {rng})')
    return value


def default_params_path() -> Path:
    """The installed demonstrator.yaml, or the source tree's copy when running from src/."""
    installed = share_file('clover_model', 'config', CONFIG_NAME)
    if installed is not None:
        return installed
    return Path(__file__).resolve().parents[2] / 'config' / CONFIG_NAME


def params_from_mapping(data: Mapping[str, Any], source: str = 'parameters') -> Params:
    """Build Params from a mapping, reporting missing and unknown keys by name."""
    if not isinstance(data, Mapping):
        raise ParameterError(f'{source}: expected a mapping of parameter names to values')
    known = names()
    unknown = [k for k in data if k not in known]
    if unknown:
        raise ParameterError(f'{source}: unknown parameter {unknown[0]!r}; known: {", ".join(known)}')
    missing = [k for k in known if k not in data]
    if missing:
        raise ParameterError(f'{source}: missing parameter(s) {", ".join(missing)}')
    values = {k: _yaml_number(data[k]) for k in known}
    try:
        return Params(**values)
    except ParameterError as exc:
        raise ParameterError(f'{source}: {exc}') from None


def _yaml_number(value: Any) -> Any:
    """YAML 1.1 reads `1e3` (no dot, unsigned exponent) as a string: accept it as a number."""
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            return value
    return value


def load_params(path: str | Path | None = None,
                overrides: Mapping[str, Any] | None = None) -> Params:
    """Load a parameter file (default: the demonstrator) and apply overrides, validated."""
    path = Path(path) if path is not None else default_params_path()
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ParameterError(f'cannot read parameter file {path}: {exc.strerror or exc}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
        raise ParameterError(f'{path}: not valid YAML ({first})') from None
    data = dict(data) if isinstance(data, Mapping) else data
    if isinstance(data, dict) and overrides:
        data.update(overrides)
    return params_from_mapping(data, source=str(path))


def parse_assignment(text: str) -> tuple[str, float]:
    """Parse one `NAME=VALUE` override, as given to --set."""
    name, sep, value = text.partition('=')
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f'expected NAME=VALUE, got {text!r}')
    if name not in names():
        raise ParameterError(f'unknown parameter {name!r}; known: {", ".join(names())}')
    try:
        return name, float(value)
    except ValueError:
        raise ParameterError(f'parameter {name}: {value.strip()!r} is not a number') from None
