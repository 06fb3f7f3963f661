"""The fork server that a sweep's local Dask workers fork from.

Lives here: :func:`start_worker_server` and :data:`WORKER_PRELOAD`, with the two Dask settings
they read (``distributed.worker.multiprocessing-method`` and
``distributed.nanny.pre-spawn-environ``). Not here: the sweep itself or its cluster
(``sweep.py``).

Light on purpose: until the server is asked for, this module imports only the standard library,
yaml and ``dask.config`` (about 0.15 s), not ``distributed``, numpy or the simulator. So
``acomms-sim sweep`` starts the server as its first act (``cli/app.py``), and the server's
imports, the seconds that every worker needs before its first run, run on the second core while
the command imports and validates (docs/performance.md, "Sweeps").
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from typing import Any

WORKER_PRELOAD = ("distributed", "acomms_sim.runner", "acomms_sim.scenario.load",
                  "acomms_sim.scenario.build", "acomms_sim.sweep")
"""What the local workers' fork server imports before it forks them: Dask's worker and
everything one run needs (numpy, pandas, pyarrow, scipy, pydantic and filterpy come with
them). This module comes last (``acomms_sim.sweep`` imports it), and in the server its import
ends with :func:`warm_up`."""

SERVER_MARK = "ACOMMS_SIM_WORKER_SERVER"
"""In the environment the fork server is started with, and only there (it is taken out of
the server's environment before a worker is forked, and out of the caller's once the server is
started): tells this module, when the server imports it, that it is in the server."""

METHOD = "distributed.worker.multiprocessing-method"
ENVIRON = "distributed.nanny.pre-spawn-environ"

_started_env: dict[str, str] | None = None
"""The environment the running server was started with (None: not started here)."""


def _dask_settings() -> tuple[str, dict[str, str]] | None:
    """Dask's worker start method and the environment a Nanny sets before it spawns a worker,
    as ``distributed`` sees them; None without ``distributed``.

    Once ``distributed`` is imported, from its configuration. Before, from the same sources
    without importing it: ``dask.config`` (the user's YAML files and ``DASK_*`` variables) over
    the defaults in ``distributed/distributed.yaml``, which is all that ``distributed.config``
    adds for these two keys.
    """
    import dask.config

    if "distributed" in sys.modules:
        view: Any = dask.config.config
    else:
        spec = importlib.util.find_spec("distributed")
        if spec is None or not spec.submodule_search_locations:
            return None
        import yaml

        text = (Path(list(spec.submodule_search_locations)[0]) / "distributed.yaml"
                ).read_text(encoding="utf-8")
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        view = dask.config.merge(yaml.load(text, Loader=loader), dask.config.config)
    method = str(dask.config.get(METHOD, "spawn", config=view))
    raw = dask.config.get(ENVIRON, {}, config=view) or {}
    env = {str(k): os.environ.get(str(k), str(v)) for k, v in raw.items() if v is not None}
    if env.get("PYTHONHASHSEED") in (None, "0"):
        env["PYTHONHASHSEED"] = "6640"  # as distributed.nanny.Nanny does
    return method, env


def start_worker_server() -> bool:
    """Start, without waiting for it, the fork server that local Dask workers fork from.

    The server is a fresh interpreter (as a spawned worker would be: no threads, no state of
    the caller's) that imports :data:`WORKER_PRELOAD` once; each worker is then a fork of it,
    ready at once, where a spawned worker imports all of it again (seconds per worker, on a
    machine whose cores the runs need). It starts with Dask's
    ``distributed.nanny.pre-spawn-environ`` (``OMP_NUM_THREADS=1``, ...) and the hash seed a
    Nanny gives its spawned workers, so a worker's environment is what it would be under
    ``spawn``. One server serves the process's lifetime (later calls and sweeps reuse it); it
    exits with the process. Calling it again is cheap and checks the settings again.

    Returns
    -------
    bool
        Whether local workers should fork from the server. False where it does not apply (no
        fork server on this platform, e.g. Windows, no ``distributed``, or the Dask
        configuration sets ``distributed.worker.multiprocessing-method`` to ``fork`` or
        ``forkserver`` itself): workers start as Dask starts them. False too if a server
        started earlier in this process got another environment than the settings now give
        (Dask's configuration changed in between): a worker never runs with an environment
        that ``spawn`` would not give it.
    """
    global _started_env
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return False
    settings = _dask_settings()
    if settings is None or settings[0] != "spawn":
        return False
    env = settings[1]
    if _started_env is not None and _started_env != env:
        return False
    from multiprocessing import forkserver

    ctx = multiprocessing.get_context("forkserver")
    if "distributed" in sys.modules:
        import dask
        from distributed.utils import get_mp_context

        with dask.config.set({METHOD: "forkserver"}):
            get_mp_context()  # Dask sets its own preload list once: before ours, not after
    os.environ.update(env)  # what a Nanny does before it spawns (see its docstring)
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    before = os.environ.get(SERVER_MARK)
    os.environ[SERVER_MARK] = "1"
    try:
        forkserver.ensure_running()
    finally:
        if before is None:
            del os.environ[SERVER_MARK]
        else:
            os.environ[SERVER_MARK] = before
    _started_env = dict(env)
    return True


def warm_up() -> None:
    """Load, in this process, what a run would otherwise load on its first call: numba's
    compiled kernels (``compiled.warm_up`` on the default vehicle's control law: from numba's
    cache, about 0.4 s of CPU, 0.3 s of it numba's own set-up on its first kernel) and the
    modules a first run imports lazily (pyarrow's pandas conversion, pydantic's type adapter).

    Called by the fork server at the end of its imports, so that every worker, a fork of it,
    has them (a worker's first run then costs what the others do, not 0.5 s more; once for the
    sweep instead of once per worker). What it leaves behind besides the loaded kernels is
    keyed by its own objects: the default vehicle's gains and their ``LawConstants`` (compared
    by identity, so ``compiled``'s pattern cache entry for them is never a run's), so no run
    reads it and the results do not change (tested byte for byte). Best effort: an error here
    leaves the loading to the first run, as before.
    """
    import importlib

    try:
        from acomms_sim.agent.control import compiled
        from acomms_sim.agent.control.lqr import design_lqr
        from acomms_sim.agent.dynamics.params import VehicleParams

        params = VehicleParams()
        compiled.warm_up(compiled.law_constants(design_lqr(params), params))
    except Exception:  # noqa: BLE001 - the first run loads them instead
        pass
    for name in ("pyarrow.pandas_compat", "pydantic.type_adapter"):
        try:
            importlib.import_module(name)
        except ImportError:
            pass


if os.environ.pop(SERVER_MARK, None) == "1":  # this process is the fork server
    warm_up()
