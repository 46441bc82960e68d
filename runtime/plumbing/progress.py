"""Progress bars (tqdm) that only a terminal sees: logs and CI output stay clean."""
from __future__ import annotations

__all__ = ["progress_bar"]


class _Null:
    def update(self, *_):
        pass

    def close(self):
        pass


def progress_bar(total: float, enabled: bool, unit: str, fmt: str | None = None, delay: float = 3.0):
    """A tqdm bar over ``total`` (shown after ``delay`` seconds, on a terminal only),
    or an object with the same ``update``/``close`` that shows nothing."""
    if not enabled:
        return _Null()
    try:
        from tqdm import tqdm
    except ImportError:
        return _Null()
    kw = {"bar_format": fmt} if fmt else {}
    return tqdm(total=total, unit=unit, delay=delay, leave=False, disable=None, **kw)
