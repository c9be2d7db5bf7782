"""The IMC step compiled once per machine: ``imc_step.cpp``, built by torch's extension tools.

:class:`~workers.controllers.imc.IMCController` runs its control step through this
module's ``Step`` when it builds, and through its own Python calls otherwise: both issue
the same ATen operations in the same order on the same tensors, so a record does not
depend on which ran (tested bit for bit).

The built library is cached under ``NURSERY_CACHE_DIR`` (default ``~/.cache/nursery``)
in a folder named by a hash of the source, the build flags and the torch and Python
versions, so a changed source or another torch builds anew and never loads a stale
library. The first build on a machine takes about 35 s of one core (g++ and ninja,
through ``torch.utils.cpp_extension.load`` in a private temporary folder); the library
is then moved into place in one atomic rename. There is no lock: workers that start at
once may each build, the first rename wins, and a worker killed mid-build leaves only
its temporary folder, never a lock that would stall the others. Later processes import
the cached library in milliseconds. The service's warm-up task builds it at start
(``service.runtime``).

``NURSERY_IMC_COMPILED=0`` turns it off (the Python step runs).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import logging
import os
import platform
import shutil
import sys
import tempfile
from pathlib import Path
from types import ModuleType

SOURCE = Path(__file__).with_name("imc_step.cpp")
"""The C++ source of the step."""
ENV_SWITCH = "NURSERY_IMC_COMPILED"
"""Environment variable: ``0`` keeps the Python step."""
ENV_CACHE = "NURSERY_CACHE_DIR"
"""Environment variable: where built libraries are cached (default ``~/.cache/nursery``)."""
MODULE_NAME = "nursery_imc_step"
CFLAGS = ("-O2",)

log = logging.getLogger(__name__)


def enabled() -> bool:
    """Whether the compiled step may be used (``NURSERY_IMC_COMPILED`` is not ``0``)."""
    return os.environ.get(ENV_SWITCH, "1").strip() != "0"


def step_module() -> ModuleType | None:
    """The built module, or None when it is switched off (read at each call) or cannot
    be built here (no compiler, no ninja: the reason is logged once); the Python step
    then runs."""
    return _built() if enabled() else None


def library_path() -> Path:
    """Where this source's library is cached for the torch and Python that run."""
    import torch

    key = hashlib.sha256()
    for part in (SOURCE.read_bytes(), " ".join(CFLAGS).encode(), torch.__version__.encode(),
                 sys.version.encode(), platform.machine().encode()):
        key.update(part)
        key.update(b"\0")
    root = Path(os.environ.get(ENV_CACHE) or Path.home() / ".cache" / "nursery")
    return root / "imc_step" / key.hexdigest()[:16] / f"{MODULE_NAME}.so"


@functools.cache
def _built() -> ModuleType | None:
    """Loads the cached library, building it first if it is not there; once per process."""
    try:
        target = library_path()
        if not target.exists():
            return _build(target)
        return _import(target)
    except Exception as exc:  # noqa: BLE001 - any failure leaves the Python step
        text = str(exc).strip()
        first = text.splitlines()[0] if text else ""
        log.warning("the compiled IMC step is not available (%s: %s); the Python step "
                    "runs, with the same results", type(exc).__name__, first[:200])
        return None


def _build(target: Path) -> ModuleType:
    """Builds in a private folder beside ``target``, then renames the library into place."""
    from torch.utils import cpp_extension

    # torch skips the build of a name it has built in this process before (whatever the
    # folder); this folder is new, so it must build
    getattr(cpp_extension.JIT_EXTENSION_VERSIONER, "entries", {}).pop(MODULE_NAME, None)
    _put_ninja_on_path()
    target.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="build-", dir=target.parent))
    try:
        module = cpp_extension.load(name=MODULE_NAME, sources=[str(SOURCE)],
                                    extra_cflags=list(CFLAGS), build_directory=str(work),
                                    verbose=False)
        os.replace(work / f"{MODULE_NAME}.so", target)
        return module
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _import(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _put_ninja_on_path() -> None:
    """torch's loader runs ``ninja`` from PATH; a virtual environment's own ``ninja``
    (the PyPI package) sits beside its Python, which a worker's PATH may not name."""
    if shutil.which("ninja") is not None:
        return
    here = Path(sys.executable).parent
    if (here / "ninja").exists():
        os.environ["PATH"] = f"{here}{os.pathsep}{os.environ.get('PATH', '')}"
