"""Node settings declared once: type, default, description, range, start-only, old names.

A node's config dataclass gives each field `setting(...)`; from that one table come its checks
(`check`), its command-line options (`add_arguments`, `from_namespace`) and, through
`clover_msgs_py.contract.parameters`, its ROS parameters with descriptors: the names of a
quantity cannot drift apart between the dataclass, the YAML, the parameter and the flag.
Pure: no rclpy here (the ROS side is in the contract).
"""
from __future__ import annotations

import argparse
import math
from dataclasses import MISSING, dataclass, field, fields

from .errors import CloverError, InputError


@dataclass(frozen=True)
class Setting:
    """What one field means: description (with its unit), closed range, start-only or runtime."""
    description: str
    kind: type                             # bool, int, float, str, or tuple (of str)
    range: tuple[float, float] | None = None   # closed [min, max]; checked and published
    runtime: bool = False                  # may change while the node runs (else read_only)
    unset: object = None                   # the ROS value that stands for None ("not given")
    choices: tuple | None = None
    metavar: str | None = None
    cli: bool = True                       # also a command-line option (where the node has them)

    def ros_range(self) -> tuple[float, float] | None:
        """The descriptor's range: the field's range widened to admit the `unset` value."""
        if self.range is None:
            return None
        lo, hi = self.range
        if isinstance(self.unset, (int, float)) and not isinstance(self.unset, bool):
            lo, hi = min(lo, self.unset), max(hi, self.unset)
        return lo, hi

    def text(self) -> str:
        """The description with the range and the unset value, for --help and the descriptor."""
        out = self.description
        if self.choices:
            out += '; one of ' + ', '.join(map(_num, self.choices))
        elif self.range is not None:
            out += f'; range {_num(self.range[0])}..{_num(self.range[1])}'
        if self.unset is not None and self.unset != '':
            out += f'; as a parameter {_num(self.unset)} = not set'
        return out


def _num(x) -> str:
    return f'{x:g}' if isinstance(x, float) else str(x)


def setting(default, description: str, *, kind: type | None = None, **kw):
    """A dataclass field carrying its Setting; `kind` defaults to the default's (or unset's) type."""
    k = kind or type(default if default is not None else kw.get('unset'))
    if k is list:
        k = tuple
    return field(default=default, metadata={'setting': Setting(description, k, **kw)})


def settings(cls) -> dict[str, tuple[Setting, object]]:
    """name -> (Setting, default) of every field of a config dataclass that has one."""
    out = {}
    for f in fields(cls):
        s = f.metadata.get('setting')
        if s is not None:
            out[f.name] = (s, f.default if f.default is not MISSING else f.default_factory())
    return out


def renamed(cls) -> dict[str, str]:
    """Old name -> new name (the class attribute RENAMED): refused with the new name, never mapped."""
    return dict(getattr(cls, 'RENAMED', {}))


def renamed_reason(old: str, new: str, flag: bool = False) -> str:
    """The one-line refusal of an old name."""
    if flag:
        return f"--{old.replace('_', '-')} was renamed: use --{new.replace('_', '-')}"
    return f"parameter '{old}' was renamed: use '{new}'"


def check(obj, error: type[CloverError]) -> None:
    """Type, finiteness, range and choices of every setting of `obj`; raises `error` with the reason."""
    for name, (s, _) in settings(type(obj)).items():
        value = getattr(obj, name)
        if value is None:
            continue
        want = (int, float) if s.kind is float else s.kind
        if (isinstance(value, bool) and s.kind is not bool) or not isinstance(value, want):
            raise error(f'parameter {name!r} must be {s.kind.__name__}, got {value!r}')
        if s.kind is tuple and not all(isinstance(v, str) for v in value):
            raise error(f'parameter {name!r} must be a list of strings, got {value!r}')
        if s.kind is float and not math.isfinite(value):
            raise error(f'parameter {name!r} must be finite, got {value!r}')
        if s.range is not None and not s.range[0] <= value <= s.range[1]:
            raise error(f'parameter {name!r} = {value!r} is out of range '
                        f'{_num(s.range[0])}..{_num(s.range[1])} ({s.description})')
        if s.choices is not None and value not in s.choices:
            raise error(f'parameter {name!r} = {value!r} is not one of {", ".join(map(_num, s.choices))}')


def flag(name: str) -> str:
    """The command-line flag of a setting: the same name, dashes for underscores."""
    return '--' + name.replace('_', '-')


class _Renamed(argparse.Action):
    """An old flag: noted, and refused by `from_namespace` in one line (argparse's errors print usage)."""
    def __call__(self, parser, namespace, values, option_string=None):
        namespace.renamed_flags = [*getattr(namespace, 'renamed_flags', []), (self.dest, self.const)]


def add_arguments(parser, cls, group=None) -> None:
    """One option per setting of `cls` (cli=True), plus a refusal for each old name."""
    target = group or parser
    for name, (s, default) in settings(cls).items():
        if not s.cli:
            continue
        kw = {'help': s.text(), 'dest': name}
        if s.kind is bool:
            kw.update(action='store_true')
        elif s.kind is tuple:
            kw.update(action='append', default=list(default), metavar=s.metavar or 'VALUE')
        else:
            # choices and ranges are the dataclass's checks (one line), not argparse's (usage + line)
            kw.update(type=s.kind, default=default, metavar=s.metavar or name.upper())
        target.add_argument(flag(name), **kw)
    for old, new in renamed(cls).items():
        parser.add_argument(flag(old), dest=old, action=_Renamed, const=new, nargs='?',
                            default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def from_namespace(cls, ns, **extra):
    """The config from parsed options (lists become tuples); `extra` fills fields without options.

    Raises InputError for an old flag, naming the new one."""
    for old, new in getattr(ns, 'renamed_flags', []):
        raise InputError(renamed_reason(old, new, flag=True))
    values = {}
    for name, (s, default) in settings(cls).items():
        v = getattr(ns, name, default)
        values[name] = tuple(v) if isinstance(v, list) else v
    values.update(extra)
    return cls(**values)


def to_ros(s: Setting, value):
    """A field's value as a ROS parameter value (None -> unset, tuple -> list)."""
    if value is None:
        return s.unset
    if s.kind is tuple:
        return list(value) if value else ['']      # rclpy cannot infer an empty array's type
    return value


def from_ros(s: Setting, value):
    """A ROS parameter value as the field's value (unset -> None, list -> tuple)."""
    if s.kind is tuple:
        return tuple(v for v in value if v)
    if s.unset is not None and value == s.unset:
        return None
    if s.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value
