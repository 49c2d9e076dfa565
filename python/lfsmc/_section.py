"""What every section class of ``lfsmc._sections`` (generated from the core's schema) shares:
construction checks the section through the core (one line naming the key, as a file giving
the value would get), values are normalised as the core gives them (ints given for floats
become floats, lists become tuples), and a scenario's sections are built from the core's
table without a second check (:meth:`Section._view`)."""

from __future__ import annotations

import keyword
from dataclasses import fields
from typing import Any, ClassVar

from . import _lfsmc
from .errors import ScenarioError


def toml_name(attr: str) -> str:
    """The file's name of a field: ``lambda_`` -> ``lambda``."""
    return attr[:-1] if attr.endswith("_") and keyword.iskeyword(attr[:-1]) else attr


class Section:
    """A section of the scenario file: one frozen dataclass per schema section."""

    __slots__ = ()
    #: the schema section the class is checked as
    _PATH: ClassVar[str]
    #: the path its keys are named under in messages when constructed alone
    _LABEL: ClassVar[str]

    def __post_init__(self, _section: str | None = None) -> None:
        normal = _lfsmc.check_section(self._PATH, self.to_table(), _section or self._LABEL)
        for f in fields(self):  # type: ignore[arg-type]
            # frozen: normalisation on construction has to bypass __setattr__
            object.__setattr__(self, f.name, normal[toml_name(f.name)])

    def to_table(self) -> dict[str, Any]:
        """The section as the file's table: TOML key names, vectors as lists."""
        return {toml_name(f.name): _plain(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]

    @classmethod
    def _view(cls, table: dict[str, Any]) -> Any:
        """The section of a table the core wrote (vectors as tuples), not checked again."""
        obj = object.__new__(cls)
        for f in fields(cls):  # type: ignore[arg-type]
            object.__setattr__(obj, f.name, table[toml_name(f.name)])
        return obj


class SectionGroup:
    """Sections under one dotted path (``[disturbance.leader]``, ``[disturbance.follower]``)."""

    __slots__ = ()
    _PATH: ClassVar[str]
    #: each member's class
    _MEMBERS: ClassVar[dict[str, type[Section]]]

    def __post_init__(self) -> None:
        for name, cls in self._MEMBERS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ScenarioError(f"{self._PATH}.{name}: must be a {cls.__name__} (got {_lfsmc.show(value)})")

    def to_table(self) -> dict[str, Any]:
        """The sections as the file's tables."""
        return {name: getattr(self, name).to_table() for name in self._MEMBERS}

    @classmethod
    def _view(cls, table: dict[str, Any]) -> Any:
        """The sections of a table the core wrote, not checked again."""
        obj = object.__new__(cls)
        for name, member in cls._MEMBERS.items():
            object.__setattr__(obj, name, member._view(table[name]))
        return obj


class SimMethods:
    """What ``[sim]`` computes from its keys."""

    __slots__ = ()
    ts: float
    t_final: float

    def n_samples(self) -> int:
        """Number of samples of the run, ``round(t_final / ts) + 1`` (k = 0 .. round(t_final / ts)).

        The core counts them: halves round away from zero (Rust's ``f64::round``), not to
        even as Python's ``round`` does: ts = 0.5, t_final = 1.25 gives 4 samples.
        """
        return int(_lfsmc.n_samples(self.ts, self.t_final))


def _plain(value: Any) -> Any:
    """A value as the file's table holds it: tuples (vectors, points) as lists."""
    return [_plain(v) for v in value] if isinstance(value, tuple) else value
