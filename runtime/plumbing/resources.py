"""Where the package's data lives: generated kernels, hand-written C, shipped scenes.

In a source checkout they are the top-level folders ``generated/`` and
``scenes/`` and ``runtime/native/csrc``; in an installed package (wheel, non-editable
install) ``generated/`` and ``scenes/`` travel inside the package as
``runtime/generated`` and ``runtime/scenes`` (see ``pyproject.toml``).  Both are
found through ``importlib.resources``, so every command works from any folder.
"""
from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

from .errors import KernelBuildError

__all__ = ["generated_dir", "csrc_dir", "scenes_dir", "example_scenes", "example_path"]

_CHECKOUT = Path(__file__).resolve().parents[2]     # the repository, when run from one


def _data_dir(name: str) -> Path:
    packaged = Path(str(resources.files("runtime") / name))
    if packaged.is_dir():
        return packaged
    checkout = _CHECKOUT / name
    if checkout.is_dir():
        return checkout
    raise KernelBuildError(f"the package data folder {name!r} is missing (looked in {packaged} and "
                           f"{checkout}): reinstall rotplate")


@lru_cache(maxsize=None)
def generated_dir() -> Path:
    """Emitted C kernels and derived equations (``make derive`` writes them)."""
    return _data_dir("generated")


@lru_cache(maxsize=None)
def csrc_dir() -> Path:
    """Hand-written runtime C: integrator, system right-hand side, eigensolver."""
    return Path(str(resources.files("runtime.native") / "csrc"))


@lru_cache(maxsize=None)
def scenes_dir() -> Path:
    """The shipped example scenes (one per result of the paper)."""
    return _data_dir("scenes")


def example_scenes() -> dict[str, Path]:
    """The shipped scenes (one per result of the paper, the sweeps, the extensions).

    Returns
    -------
    dict
        ``{name: path}``, sorted by name.
    """
    return {p.stem: p for p in sorted(scenes_dir().glob("*.toml"))}


def example_path(name: str) -> Path:
    """Path of a shipped scene by name.

    Parameters
    ----------
    name : str
        ``torque60_hoc`` or ``torque60_hoc.toml``.

    Returns
    -------
    pathlib.Path
        The scene file inside the installed package (or the checkout).

    Raises
    ------
    KeyError
        There is no shipped scene of that name.
    """
    stem = name[:-5] if name.endswith(".toml") else name
    found = example_scenes()
    if stem not in found:
        raise KeyError(stem)
    return found[stem]
