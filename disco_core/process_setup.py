"""A process's environment, set once by its entry point (a node's ``main``, the ``disco`` command,
pytest's conftest), never as a side effect of importing a module.

The settings are read by libraries when *they* are first imported or first load something:
MuJoCo picks its OpenGL back-end at ``import mujoco``, Hugging Face decides at load time whether it
may reach the hub, torch sizes its thread pool on first use. So the entry point calls
``configure_process()`` before it imports anything that renders, embeds or trains. A value the user
already set in the environment wins (``setdefault``), so ``MUJOCO_GL=osmesa disco ...`` still works.
"""
from __future__ import annotations

import os
import sys

# Headless rendering: EGL (GPU or Mesa's software EGL) needs no display; osmesa is the fallback a
# user may choose. PyOpenGL must agree with MuJoCo, or their contexts do not mix.
RENDER_ENV = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
# Text models ship inside PyPI packages here: never try to download (no network on a cell either).
OFFLINE_ENV = {"HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
# BLAS / OpenMP pools read these when their library loads.
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def configure_process(threads: int | None = None, environ: dict | None = None) -> dict[str, str]:
    """Set the rendering back-end, the offline flags and (when ``threads`` is given) the BLAS /
    OpenMP / torch thread counts, each only where the environment does not already say.

    threads: None leaves thread counts alone; n >= 1 sets the *default* for the BLAS / OpenMP
    variables (torch reads OMP_NUM_THREADS when first imported) and, if torch is already
    imported, ``torch.set_num_threads(n)``. environ: the mapping to write (``os.environ`` by default; tests pass a
    dict). Returns the variables this call set.
    """
    env = os.environ if environ is None else environ
    wanted = dict(RENDER_ENV, **OFFLINE_ENV)
    if threads is not None:
        if int(threads) < 1:
            raise ValueError(f"threads: {threads}, must be >= 1")
        wanted.update({var: str(int(threads)) for var in THREAD_VARS})
    set_now = {k: v for k, v in wanted.items() if k not in env}
    env.update(set_now)
    if threads is not None and environ is None:
        set_torch_threads(int(threads))
    return set_now


def set_torch_threads(threads: int) -> None:
    """``torch.set_num_threads`` if torch is already imported. If it is not, nothing is imported
    here: torch sizes its pool from OMP_NUM_THREADS when it is first imported, which
    ``configure_process`` has set, so a process that may never need torch does not pay its
    import at start-up."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(max(1, int(threads)))
