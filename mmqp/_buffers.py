"""Buffers written in place and handed out read-only, kept linked through copies and pickles."""

from __future__ import annotations

from operator import attrgetter
from typing import Any, ClassVar

import numpy as np


def read_only(buffer: np.ndarray) -> np.ndarray:
    """A read-only view of ``buffer``: it sees every later write to the buffer, and the tick
    hands it out without toggling the buffer's flags (two numpy calls per update)."""
    view = buffer.view()
    view.setflags(write=False)
    return view


class ReadOnlyViews:
    """Mixin for objects that hand out read-only views of buffers they rewrite.

    :attr:`VIEWS` pairs each view's attribute with its buffer's (a dotted path: an attribute
    of an attribute). A copy or a pickle of a view would be an array of its own, no longer
    rewritten with the buffer; the views are made again from the buffers instead.
    """

    VIEWS: ClassVar[tuple[tuple[str, str], ...]] = ()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for view, _ in self.VIEWS:
            state.pop(view, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        for view, buffer in self.VIEWS:
            setattr(self, view, read_only(attrgetter(buffer)(self)))
