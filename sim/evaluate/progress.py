"""The runners' progress bar (tqdm on stderr), or a bar that shows nothing."""

from __future__ import annotations

__all__ = ["progress_bar"]


class _NoBar:
    def update(self, n=1):
        pass

    def close(self):
        pass


def progress_bar(total: int, enabled: bool, desc: str, *, initial: int = 0,
                 unit: str = "item"):
    """A tqdm bar on stderr (or a no-op bar where ``enabled`` is false)."""
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit=unit, leave=True,
                dynamic_ncols=True)
