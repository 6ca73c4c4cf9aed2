"""How a channel is shown: one colour and one label per channel (``"input"`` and every
method of :data:`beamforming.METHODS`) across every figure and table of the project.

A method's colour and label are registered with it (``@register(..., label=...,
colour=...)`` in :mod:`beamforming.registry`); only the input channel's live here.
:data:`METHOD_COLOURS` and :data:`LABELS` are live read-only views of the registry, so a
method registered later (a plugin's) is in them too.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from beamforming.registry import INPUT_COLOUR, METHODS

__all__ = ["METHOD_COLOURS", "LABELS", "INPUT_LABEL", "method_colour", "method_label"]

#: Display name of the input channel.
INPUT_LABEL = "Input"


class _ChannelView(Mapping):
    """``{channel: attribute}`` read from the registry at each access."""

    def __init__(self, attribute: str, input_value: str):
        self._attribute, self._input = attribute, input_value

    def __getitem__(self, name: str) -> str:
        if name == "input":
            return self._input
        return getattr(METHODS[name], self._attribute)

    def __iter__(self) -> Iterator[str]:
        yield "input"
        yield from METHODS

    def __len__(self) -> int:
        return 1 + len(METHODS)


#: Matplotlib colour of each channel (live view of the registry).
METHOD_COLOURS: Mapping[str, str] = _ChannelView("colour", INPUT_COLOUR)
#: Display name of each channel (live view of the registry).
LABELS: Mapping[str, str] = _ChannelView("label", INPUT_LABEL)


def method_colour(name: str) -> str:
    """The colour of channel ``name`` (``"input"`` or a registered method name).

    Raises
    ------
    ValueError
        When ``name`` is neither (register the method, or load its plugin, first).
    """
    try:
        return METHOD_COLOURS[name]
    except KeyError:
        raise ValueError(f"method {name!r} is not registered, so it has no colour; pass "
                         f"one of {', '.join(METHOD_COLOURS)}") from None


def method_label(name: str) -> str:
    """The display name of channel ``name``; an unregistered name shows as itself
    (e.g. a column of an old results file)."""
    return LABELS.get(name, name)
