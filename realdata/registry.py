"""The one registry idiom of the project: a name -> item mapping that says what it holds.

Encoders (:data:`model.network.ENCODERS`), completers (:data:`model.completers.COMPLETERS`),
part families (:data:`synth.parts.FAMILIES`), camera presets
(:data:`synth.camera_models.CAMERA_PRESETS`), artifact models
(:data:`synth.artifacts.models.ARTIFACT_MODELS`) and sparsifiers
(:data:`realdata.sparsify.SPARSIFIERS`) are each a :class:`Registry`: a read-only mapping
(``name in r``, ``r[name]``, ``sorted(r)``) whose :meth:`~Registry.lookup` raises
:class:`UnknownNameError` naming the kind and the known names.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(ValueError, KeyError):
    """A name no registry entry has; a ValueError (bad config value) and a KeyError (lookup)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class Registry(Mapping[str, T], Generic[T]):
    """Items by name, in the order given; ``kind`` names what they are in errors."""

    def __init__(self, kind: str, items: Mapping[str, T]):
        self.kind = kind
        self._items = dict(items)

    def __getitem__(self, name: str) -> T:
        return self.lookup(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def lookup(self, name: str) -> T:
        """The item named ``name``, or :class:`UnknownNameError` listing the known names."""
        try:
            return self._items[name]
        except (KeyError, TypeError):
            known = ", ".join(sorted(self._items))
            raise UnknownNameError(f"unknown {self.kind} {name!r}; known: {known}") from None

    def check(self, name: str) -> str:
        """``name`` if registered, else :class:`UnknownNameError` (for config validation)."""
        self.lookup(name)
        return name

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {sorted(self._items)})"
