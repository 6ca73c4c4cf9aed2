"""One colour per method across all figures: every registered method (and the input
channel) has a colour in the shared view of the registry, and no two share one."""

import matplotlib.colors as mcolors
import pytest

import beamforming
from beamforming.colours import LABELS, METHOD_COLOURS, method_colour


def test_every_channel_has_a_distinct_label():
    # the label names the channel in tables and legends: two alike would be ambiguous
    labels = [LABELS[c] for c in ["input", *beamforming.METHODS]]
    assert all(labels) and len(set(labels)) == len(labels), labels


def test_colours_are_distinct_rgb():
    # compare as RGB so "k" and "black" (or "0.0") count as the same colour
    rgb = {name: mcolors.to_rgb(c) for name, c in METHOD_COLOURS.items()}
    assert len(set(rgb.values())) == len(rgb), rgb


def test_unknown_method_names_the_map():
    with pytest.raises(ValueError, match="'not_a_method' is not registered.*rlsfi_1d"):
        method_colour("not_a_method")


def test_study_reexports_the_same_map():
    from sim.evaluate import tables
    assert tables.METHOD_COLOURS is METHOD_COLOURS


def test_one_colour_picker_for_methods_and_localisers():
    """Both registries pick through sim.checks.unique_colour: a spare where none is
    asked for, one line naming the entry where the colour is taken or no colour."""
    from sim.checks import unique_colour

    taken = {"tab:blue": "rlsfi_1d"}
    assert unique_colour(None, taken, ("tab:blue", "gold"), "method 'x'") == "gold"
    assert unique_colour("Navy", taken, (), "method 'x'") == "Navy"
    with pytest.raises(ValueError, match=r"^colour 'TAB:BLUE' of localiser 'x' is already "
                                         r"the colour of 'rlsfi_1d'; pass another$"):
        unique_colour("TAB:BLUE", taken, (), "localiser 'x'")
    with pytest.raises(ValueError, match="no spare colour left for method 'x'"):
        unique_colour(None, taken, ("tab:blue",), "method 'x'")
    with pytest.raises(ValueError, match="must be a matplotlib colour name, got 3"):
        unique_colour(3, taken, (), "method 'x'")
