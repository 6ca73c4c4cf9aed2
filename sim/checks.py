"""Input checks shared by every module, so that bad input gets one clear ValueError.

Plain functions that take the user's value and its name and return it converted, or
raise a ``ValueError`` that names the parameter, its unit and the offending value.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["positive_number", "sampling_rate", "check_freqs", "writable_dir", "available_memory",
           "check_memory", "output_dir", "output_dir_problem", "unique_colour"]


def positive_number(value, name: str, unit: str = "") -> float:
    """``value`` as a finite float > 0, else a ValueError naming ``name`` and ``unit``.

    >>> positive_number(0.0875, "radius", "m")
    0.0875
    """
    units = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number{units}, got {value!r}")
    x = float(value)
    if not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name} must be finite and > 0{units}, got {value!r}")
    return x


def sampling_rate(fs, *, whole: bool = False) -> float | int:
    """Validate a sampling rate in Hz.

    Parameters
    ----------
    fs : number
        Sampling rate in Hz; must be finite and > 0.
    whole : bool
        Require a whole number of hertz (for audio files and sample-exact delays) and
        return it as ``int``.
    """
    kind = "a positive whole number of Hz" if whole else "a positive sampling rate in Hz"
    if isinstance(fs, bool) or not isinstance(fs, numbers.Real):
        raise ValueError(f"fs must be {kind}, got {fs!r}")
    x = float(fs)
    if not np.isfinite(x) or x <= 0 or (whole and not x.is_integer()):
        raise ValueError(f"fs must be {kind}, got {fs!r}")
    return int(x) if whole else x


def check_freqs(freqs_hz, *, allow_zero: bool = True) -> np.ndarray:
    """Validate frequencies in Hz and return them as a 1-D float array.

    Raises
    ------
    ValueError
        If any frequency is negative, non-finite, or zero where ``allow_zero`` is False.
    """
    f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    if f.ndim != 1:
        raise ValueError(f"freqs_hz must be a scalar or 1-D array, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("freqs_hz must be finite")
    if np.any(f < 0) or (not allow_zero and np.any(f == 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"freqs_hz must be {bound} Hz; got minimum {f.min():g} Hz")
    return f


def output_dir_problem(value) -> str | None:
    """Why ``value`` cannot be the output directory a user meant, or None.

    Refused: an empty or blank value (``--out ""`` would write into the current
    directory), surrounding spaces or a NUL (a quoting slip), a value that starts with
    ``-`` (an option taken for the path), the filesystem root, an existing file, and a
    path below a file."""
    from pathlib import Path

    text = str(value)
    if not text.strip():
        return "is empty; pass a directory, e.g. out/run"
    if text != text.strip() or "\0" in text:
        return (f"{text!r} starts or ends with white space or holds a NUL (a quoting "
                "slip?); pass the directory without it")
    if text.startswith("-"):
        return f"{text!r} looks like an option, not a directory; pass the directory"
    p = Path(text).expanduser()
    try:
        resolved = p.resolve()
    except (OSError, RuntimeError) as exc:
        return f"{text!r} cannot be resolved ({exc}); pass another directory"
    if resolved == Path(resolved.anchor):
        return f"{text!r} is the filesystem root; pass a directory below it"
    if p.exists() and not p.is_dir():
        return f"{text!r} is an existing file, not a directory; pass a directory"
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                return f"{text!r}: {str(parent)!r} is a file, not a directory"
            break
    return None


def output_dir(value):
    """``argparse`` type of an output directory option: the ``Path``, or a one-line
    usage error (:func:`output_dir_problem`)."""
    import argparse
    from pathlib import Path

    problem = output_dir_problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return Path(str(value)).expanduser()


def writable_dir(path, option: str):
    """Create directory ``path`` if needed and check that files can be written in it.

    Called by the command lines before any expensive work, so that an output that
    cannot be written fails first, not after the run. Returns the ``Path``.

    Raises
    ------
    ValueError
        Naming ``option`` (e.g. ``"--out"``), the path and the reason.
    """
    import tempfile
    from pathlib import Path

    problem = output_dir_problem(path)
    if problem:
        raise ValueError(f"{option} {problem}")
    p = Path(path).expanduser()
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"{option} {p} cannot be written ({exc.strerror or exc}); pass a "
                         "writable directory") from None
    return p


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), or None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(nbytes: float, what: str, fix: str) -> None:
    """Refuse work whose largest allocation ``nbytes`` exceeds the available memory.

    ``what`` names the allocation and the setting that sizes it, ``fix`` says what to
    pass instead; both go into the one-line ValueError.
    """
    avail = available_memory()
    if avail is not None and nbytes > avail:
        raise ValueError(f"{what} needs about {nbytes / 2 ** 30:.1f} GiB of memory, more "
                         f"than the {avail / 2 ** 30:.1f} GiB available; {fix}")


def unique_colour(colour, taken: dict, spares, what: str) -> str:
    """The colour of a registry entry, one per entry across its figures (the method and
    localiser registries pick theirs here).

    Parameters
    ----------
    colour : str or None
        The colour asked for (a matplotlib colour name); None: the first of ``spares``
        not taken.
    taken : dict
        ``{colour in lower case: the entry that has it}``.
    spares : sequence of str
        The colours given, in order, to entries registered without one.
    what : str
        The entry in the messages (``"method 'das'"``).

    Raises
    ------
    ValueError
        One line naming ``what``: no spare colour left, a colour that is no non-empty
        string, or one another entry has.
    """
    if colour is None:
        free = [c for c in spares if c.lower() not in taken]
        if not free:
            raise ValueError(f"no spare colour left for {what}: pass colour=...")
        return free[0]
    if not isinstance(colour, str) or not colour:
        raise ValueError(f"colour of {what} must be a matplotlib colour name, got "
                         f"{colour!r}")
    if colour.lower() in taken:
        raise ValueError(f"colour {colour!r} of {what} is already the colour of "
                         f"{taken[colour.lower()]!r}; pass another")
    return colour
