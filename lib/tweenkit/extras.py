"""The lazily imported parts of tweenkit, what installs them, and the message when one is missing.

``pip install tweenkit`` is the glTF and USD tool and library: numpy, pygltflib,
usd-core, typer and rich. usd-core's ``pxr`` is still imported only when a USD
file is read or written, so the other commands start without it. Three rarer
jobs need a pip extra, each imported lazily, only when asked for:

==========  ===================  ========================================
extra       module (package)     for
==========  ===================  ========================================
``plots``   matplotlib           ``--html`` reports, ``gimbal --plot``
``dask``    distributed          ``--dask-scheduler``
``draco``   DracoPy              the vertices of Draco-compressed meshes
==========  ===================  ========================================

(``samples``, trimesh, only regenerates ``samples/`` with ``samples/make_samples.py``;
the extra ``usd`` stays, naming usd-core again, so that old ``tweenkit[usd]`` install
lines keep working.) A job whose module is missing raises
:class:`~tweenkit.errors.MissingDependencyError` saying what to install, before any
work when it can tell (:func:`require`). Installed sizes are in tests/bench/README.md.
"""
from __future__ import annotations

import importlib.util

from tweenkit.errors import MissingDependencyError

#: job -> (the module tweenkit imports lazily, the package that provides it)
EXTRAS = {"usd": ("pxr", "usd-core"), "plots": ("matplotlib", "matplotlib"), "dask": ("distributed", "distributed"),
          "draco": ("DracoPy", "DracoPy")}

#: The jobs whose package is a core dependency (pyproject.toml): missing, it is a broken or
#: ``--no-deps`` install (or a platform without a wheel), and the package itself is the fix.
CORE = frozenset({"usd"})


def install_hint(extra: str) -> str:
    """The command that installs ``extra``'s package: ``pip install 'tweenkit[plots]'``, or
    ``pip install usd-core`` for a core dependency."""
    return f"pip install {EXTRAS[extra][1]}" if extra in CORE else f"pip install 'tweenkit[{extra}]'"


def missing(extra: str, purpose: str, detail: str = "") -> MissingDependencyError:
    """The error for ``purpose`` (``"--plot"``, ``"reading USD"``) lacking ``extra``'s module."""
    module, package = EXTRAS[extra]
    what = package if module == package else f"{package} (the {module} module)"
    if extra in CORE:
        what += ", a tweenkit dependency not installed here"
    return MissingDependencyError(f"{purpose} needs {what}: {install_hint(extra)}" + (f" ({detail})" if detail else ""))


def available(extra: str) -> bool:
    """Whether ``extra``'s module can be found (looked up, not imported: cheap)."""
    try:
        return importlib.util.find_spec(EXTRAS[extra][0]) is not None
    except (ImportError, ValueError):  # a broken install, or a module set to None in sys.modules
        return False


def require(extra: str, purpose: str) -> None:
    """Raise :func:`missing` unless ``extra`` is :func:`available`; for checks before the work."""
    if not available(extra):
        raise missing(extra, purpose)
