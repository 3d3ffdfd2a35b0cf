"""The optional parts of tweenkit, the pip extras that install them, and the message when one is missing.

``pip install tweenkit`` is the glTF tool and library: numpy, pygltflib, typer
and rich (84 MiB installed). Four jobs need more, and each imports its module
lazily, only when asked for it:

==========  ===================  ========================================  ===========================
extra       module (package)     for                                       installed (with its deps)
==========  ===================  ========================================  ===========================
``usd``     pxr (usd-core)       reading and writing ``.usd*``, convert    208 MiB
``plots``   matplotlib           ``--html`` reports, ``gimbal --plot``     98 MiB
``dask``    distributed          ``--dask-scheduler``                      38 MiB
``draco``   DracoPy              the vertices of Draco-compressed meshes   18 MiB
==========  ===================  ========================================  ===========================

(``samples``, trimesh, only regenerates ``samples/`` with ``samples/make_samples.py``.)
A job whose module is missing raises :class:`~tweenkit.errors.MissingDependencyError`
saying which extra to install, before any work when it can tell (:func:`require`).
"""
from __future__ import annotations

import importlib.util

from tweenkit.errors import MissingDependencyError

#: extra -> (the module tweenkit imports, the package that provides it)
EXTRAS = {"usd": ("pxr", "usd-core"), "plots": ("matplotlib", "matplotlib"), "dask": ("distributed", "distributed"),
          "draco": ("DracoPy", "DracoPy")}


def install_hint(extra: str) -> str:
    """The command that installs ``extra``: ``pip install 'tweenkit[usd]'``."""
    return f"pip install 'tweenkit[{extra}]'"


def missing(extra: str, purpose: str, detail: str = "") -> MissingDependencyError:
    """The error for ``purpose`` (``"--plot"``, ``"reading USD"``) lacking ``extra``'s module."""
    module, package = EXTRAS[extra]
    what = package if module == package else f"{package} (the {module} module)"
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
