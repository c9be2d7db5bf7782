"""Ray: starting or joining a cluster, and the streaming task that runs one experiment.

The task is a generator (``num_returns="streaming"``) wrapping
``workers.experiment.run_experiment``. It yields :mod:`service.stream` messages:

* first a :class:`service.stream.Start` (where it runs, and the worker's own package
  versions);
* then one :class:`service.stream.Trial` (the record and its checkpoint) per trial.

It never opens the database; the dispatcher consumes the stream and commits. Ray's own
task retries are off (``max_retries=0``): the dispatcher relaunches a dead task itself,
from the last committed trial, so no trial is recomputed or stored twice. Ray pauses
the task while :data:`service.stream.WINDOW` of its messages wait unread
(``_generator_backpressure_num_objects``).

The dispatcher's one consumer thread reads every launch: :meth:`RayLauncher.wait` is
``ray.wait`` over the tasks' generators, and :meth:`RayStream.poll` takes a message
that has arrived without blocking.

A :class:`RayLauncher` warms the cluster when it is made (at service start) and after
:meth:`RayLauncher.recover`: one :func:`warm_up_worker` task per live node imports the
worker stack (:data:`WARM_MODULES`: torch, BoTorch, MuJoCo, the controllers and the
experiment loop), so the first experiment on a node does not pay those imports; Ray
hands the next task to the idle worker that ran it. The warm-up never blocks or stops
the start: its results, or why it failed, are logged (:class:`WarmUp`).

:class:`RayLauncher` also tells the dispatcher when the cluster itself is lost (the
local raylet or GCS died, the cluster does not answer, see :meth:`RayLauncher.health`)
and restarts the local cluster or reconnects to ``RAY_ADDRESS``
(:meth:`RayLauncher.recover`); a stream that dies with its cluster raises
:class:`service.supervisor.ClusterLost`.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from typing import Any

from service.settings import Settings
from service.stream import WINDOW, End, Start, StreamMessage, Trial
from service.supervisor import ClusterLost

# Ray 2.61 reads RAY_AUTH_MODE when it is imported, not when a cluster starts: the
# setting has to be in the environment before the import below.
if _auth := Settings().ray_auth_mode:
    os.environ.setdefault("RAY_AUTH_MODE", _auth)

import ray  # noqa: E402

log = logging.getLogger(__name__)

_init_lock = threading.Lock()


def init_ray(settings: Settings) -> dict[str, Any]:
    """Starts a local Ray cluster bound to loopback, or joins ``RAY_ADDRESS``.

    Idempotent: an already initialised Ray is left as it is (tests start Ray once per
    session). Returns ``ray.init``'s context info (or an empty dict).

    ``ray.init`` replaces the process's SIGTERM handler with one that raises
    ``SystemExit``; a handler the caller installed (uvicorn's graceful shutdown) is put
    back afterwards.
    """
    with _init_lock:
        if ray.is_initialized():
            return {}
        main = threading.current_thread() is threading.main_thread()
        before = signal.getsignal(signal.SIGTERM) if main else None
        try:
            return _init(settings)
        finally:
            if main and callable(before):
                signal.signal(signal.SIGTERM, before)


def _init(settings: Settings) -> dict[str, Any]:
    # Ray reads these from the environment of this process and its children.
    os.environ["RAY_USAGE_STATS_ENABLED"] = "1" if settings.ray_usage_stats else "0"
    if settings.ray_auth_mode:
        os.environ["RAY_AUTH_MODE"] = settings.ray_auth_mode
    if settings.ray_address:
        ctx = ray.init(address=settings.ray_address, log_to_driver=False)
    else:
        _loopback_only()
        ctx = ray.init(
            address="local",
            num_cpus=settings.ray_num_cpus,
            include_dashboard=False,
            _node_ip_address="127.0.0.1",
            log_to_driver=False,
        )
    return dict(getattr(ctx, "address_info", {}) or {})


def _loopback_only() -> None:
    """Keeps a local cluster on 127.0.0.1.

    Ray 2.60 turns ``_node_ip_address="127.0.0.1"`` into the machine's address
    (``resolve_ip_for_localhost``) and its GCS then listens on every interface, unless
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` (measured: GCS on ``127.0.0.1`` only). The
    variable is read when ``ray`` is imported, here and in the processes Ray starts
    (which inherit it), so it is set in the environment and in the imported constant.
    """
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False


def cluster_cpus() -> int:
    """CPUs of the live nodes of the cluster (at least 1)."""
    try:
        return max(1, int(ray.cluster_resources().get("CPU", 1)))
    except Exception:  # noqa: BLE001 - a cluster in flux; try again next time
        return 1


def _worker_provenance(spec: Any) -> dict[str, Any]:
    """What the worker itself reports: its environment and ``workers.experiment.describe``
    (body facts, the MJCF hash it built, package versions)."""
    from service.provenance import environment

    out: dict[str, Any] = {"worker": environment()}
    try:
        from workers.experiment import describe

        out["worker"]["experiment"] = describe(spec)
    except Exception as exc:  # noqa: BLE001 - provenance must not stop an experiment
        out["worker"]["experiment"] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


@ray.remote(num_cpus=1, num_returns="streaming", max_retries=0)
def experiment_stream(
    spec: dict[str, Any],
    history: Sequence[tuple[list[float], float | None]],
    checkpoint: bytes | None,
) -> Iterator[Start | Trial]:
    """Runs one experiment from ``len(history) + 1`` to ``spec["trials"]``."""
    import torch

    torch.set_num_threads(1)
    from workers.experiment import run_experiment
    from workers.spec import ExperimentSpec

    es = ExperimentSpec.from_dict(dict(spec)).validate()
    yield Start(node=ray.get_runtime_context().get_node_id(), pid=os.getpid(),
                provenance=_worker_provenance(es))
    for rec in run_experiment(es, history=list(history), checkpoint=checkpoint):
        yield Trial.of(rec)


WARM_MODULES = (
    "numpy",
    "torch",
    "gpytorch",
    "botorch",
    "mujoco",
    "robots.sim",
    "workers.controllers.imc",
    "workers.controllers.imc_compiled",
    "workers.controllers.imc_torch",
    "workers.learners",
    "workers.experiment",
)
"""What a warm-up task imports: everything an experiment task imports before its first
trial (torch, BoTorch and MuJoCo take seconds each on a cold worker). With
``workers.controllers.imc_compiled`` among them the task also builds or loads the
compiled IMC step (about 35 s the first time on a machine, then cached on its disk)."""
WARM_UP_TIMEOUT_S = 300.0
"""How long :class:`WarmUp` waits for the warm-up tasks before it logs them as late."""
POLL_S = 0.25
"""How often the warm-up's thread looks whether it was stopped while it waits."""


@ray.remote(num_cpus=1, max_retries=0)
def warm_up_worker(modules: Sequence[str]) -> dict[str, Any]:
    """Imports ``modules`` in this worker process; returns where it ran, the time, and
    which of them the process now holds."""
    import importlib
    import sys

    t0 = time.perf_counter()
    import torch

    torch.set_num_threads(1)
    for name in modules:
        importlib.import_module(name)
    compiled = sys.modules.get("workers.controllers.imc_compiled")
    step = None
    if compiled is not None:
        step = "python" if compiled.step_module() is None else "compiled"
    return {"node": ray.get_runtime_context().get_node_id(), "pid": os.getpid(),
            "seconds": time.perf_counter() - t0,
            "modules": [m for m in modules if m in sys.modules], "imc_step": step}


class WarmUp:
    """The warm-up of one cluster: one :func:`warm_up_worker` task per live node.

    Starting it launches the tasks and returns at once; a daemon thread waits for them
    and logs each node's result, or the failure (a warm-up that fails leaves the service
    as it is: the first experiment on that node imports the stack itself).

    Args:
        modules: what each task imports (:data:`WARM_MODULES` when None).
        timeout: seconds to wait for all tasks.
    """

    def __init__(self, modules: Sequence[str] | None = None,
                 timeout: float = WARM_UP_TIMEOUT_S) -> None:
        self.modules = tuple(WARM_MODULES if modules is None else modules)
        self.timeout = timeout
        self.results: list[dict[str, Any]] = []
        self.errors: list[str] = []
        self.nodes: list[str] = []
        self._done = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> WarmUp:
        """Launches the tasks (one per live node with CPUs) and the thread that waits."""
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        launched: list[tuple[str, Any]] = []
        try:
            self.nodes = [n["NodeID"] for n in ray.nodes()
                          if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) >= 1]
            for node in self.nodes:
                where = NodeAffinitySchedulingStrategy(node, soft=False)
                launched.append((node, warm_up_worker.options(scheduling_strategy=where)
                                 .remote(list(self.modules))))
        except Exception as exc:  # noqa: BLE001 - a warm-up must never stop the start
            self._fail(f"launching the warm-up: {describe_error(exc)}")
        if not launched:
            self._done.set()
            return self
        self._thread = threading.Thread(target=self._collect, args=(launched,),
                                        name="nursery-warm-up", daemon=True)
        self._thread.start()
        return self

    def _collect(self, launched: list[tuple[str, Any]]) -> None:
        deadline = time.monotonic() + self.timeout
        try:
            for i, (node, ref) in enumerate(launched):
                try:
                    # short waits, so that stop() is heard: a call into Ray still
                    # blocked when the driver shuts Ray down ends the whole process
                    while not ray.wait([ref], timeout=min(
                            POLL_S, max(0.0, deadline - time.monotonic())))[0]:
                        if self._stopping.is_set():
                            for _, late in launched[i:]:
                                _cancel(late)
                            return
                        if time.monotonic() >= deadline:
                            raise ray.exceptions.GetTimeoutError(
                                f"no answer within {self.timeout:.0f} s")
                    res = ray.get(ref, timeout=POLL_S)
                except Exception as exc:  # noqa: BLE001 - logged, the service goes on
                    self._fail(f"node {node[:12]}: {describe_error(exc)[:500]}")
                    if isinstance(exc, ray.exceptions.GetTimeoutError):
                        _cancel(ref)
                    continue
                self.results.append(res)
                log.info("warm-up: node %s, worker pid %s imported the worker stack "
                         "in %.1f s (IMC step: %s)", node[:12], res["pid"], res["seconds"],
                         res["imc_step"])
        finally:
            self._done.set()

    def _fail(self, reason: str) -> None:
        self.errors.append(reason)
        log.warning("warm-up failed (experiments import the worker stack themselves): %s",
                    reason)

    def wait(self, timeout: float | None = None) -> bool:
        """Blocks until every task has answered or failed; whether that happened."""
        return self._done.wait(timeout)

    def stop(self, timeout: float = 5.0) -> None:
        """Stops waiting (the late tasks are cancelled) and joins the thread, so that no
        call into Ray is left running when the service shuts Ray down."""
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout)


def _cancel(ref: Any) -> None:
    """Stops a late warm-up task (its worker would otherwise hold a CPU)."""
    try:
        ray.cancel(ref, force=True)
    except Exception as exc:  # noqa: BLE001 - finished or gone meanwhile
        log.debug("cancel warm-up: %s", exc)


#: Ray processes of a local cluster without which no task runs.
_VITAL_PROCESSES = ("raylet", "gcs_server")
#: How long the cluster probe (``ray.nodes()``) may take before the cluster counts as lost.
PROBE_TIMEOUT_S = 10.0


def _local_node_id() -> str | None:
    try:
        return ray.get_runtime_context().get_node_id()
    except Exception:  # noqa: BLE001 - not connected
        return None


def cluster_error(exc: BaseException, node_id: str | None = None) -> bool:
    """Whether a Ray error says the cluster under this driver is gone (its local raylet
    died, Ray itself failed), as opposed to one task's worker or a remote node."""
    ex = ray.exceptions
    if isinstance(exc, (ex.LocalRayletDiedError, ex.RaySystemError)):
        return True
    if isinstance(exc, ex.NodeDiedError):
        return bool(node_id) and node_id in str(exc)
    return False


def dead_local_processes() -> list[tuple[str, int, int]]:
    """``(kind, pid, exit code)`` of the vital processes of the local cluster this
    process started that have exited (empty for a joined cluster)."""
    node = getattr(ray._private.worker, "_global_node", None)
    procs = getattr(node, "all_processes", None) or {}
    dead = []
    for kind in _VITAL_PROCESSES:
        for info in procs.get(kind, ()):
            proc = getattr(info, "process", None)
            rc = proc.poll() if proc is not None else None
            if rc is not None:
                dead.append((kind, proc.pid, rc))
    return dead


class RayLauncher:
    """Launches experiments as Ray streaming tasks.

    Args:
        scheduling: Ray scheduling strategy (``SPREAD`` spreads experiments over nodes).
        settings: how :meth:`recover` starts or joins a cluster again (``Settings()``
            by default).
    """

    def __init__(self, scheduling: str = "SPREAD", settings: Settings | None = None,
                 warm: bool = True) -> None:
        self.scheduling = scheduling
        self.settings = settings or Settings()
        self._probe: threading.Thread | None = None
        self._probe_result: str | None = None
        self.warm = warm
        self.warm_up: WarmUp | None = None
        self._warm_cluster()

    def _warm_cluster(self) -> None:
        """Starts a :class:`WarmUp` of the connected cluster (``warm``; never raises)."""
        if not self.warm or not ray.is_initialized():
            return
        try:
            self.warm_up = WarmUp().start()
        except Exception as exc:  # noqa: BLE001 - a warm-up must never stop the start
            log.warning("warm-up not started: %s", describe_error(exc))

    def close(self) -> None:
        """Stops the warm-up's waiting (the dispatcher calls this when it stops, before
        the service shuts Ray down)."""
        if self.warm_up is not None:
            self.warm_up.stop()

    def launch(
        self,
        spec: dict[str, Any],
        history: Sequence[tuple[list[float], float | None]],
        checkpoint: bytes | None,
    ) -> RayStream:
        node_id = _local_node_id()
        try:
            gen = experiment_stream.options(
                scheduling_strategy=self.scheduling, _generator_backpressure_num_objects=WINDOW
            ).remote(spec, list(history), checkpoint)
        except ray.exceptions.RayError as exc:
            if cluster_error(exc, node_id):
                raise ClusterLost(describe_error(exc)) from exc
            raise
        return RayStream(gen, node_id)

    def capacity(self) -> int:
        return cluster_cpus()

    def wait(self, streams: Sequence[RayStream], timeout: float) -> list[RayStream]:
        """Those of ``streams`` with a message (or their end) arrived: ``ray.wait`` over
        their generators, up to ``timeout`` seconds for the first, then every other one
        ready by then. Raises :class:`ClusterLost` if the cluster under them is gone."""
        by_gen = {id(s.generator): s for s in streams}
        gens = [s.generator for s in streams]
        try:
            ready, _ = ray.wait(gens, num_returns=1, timeout=timeout)
            if ready and len(gens) > 1:
                ready, _ = ray.wait(gens, num_returns=len(gens), timeout=0)
        except ray.exceptions.RayError as exc:
            if cluster_error(exc, _local_node_id()):
                raise ClusterLost(describe_error(exc)) from exc
            raise
        return [by_gen[id(g)] for g in ready if id(g) in by_gen]

    def health(self) -> str | None:
        """Why the cluster cannot run launches now, or None.

        Checks that Ray is initialised, that the local cluster's raylet and GCS
        processes (when this process started them) are alive, and that the cluster
        answers ``ray.nodes()`` within :data:`PROBE_TIMEOUT_S` with this driver's node
        alive.
        """
        if not ray.is_initialized():
            return "Ray is not initialised"
        dead = dead_local_processes()
        if dead:
            kind, pid, rc = dead[0]
            return f"the local {kind} (pid {pid}) exited with {rc}"
        return self._probe_cluster()

    def _probe_cluster(self) -> str | None:
        if self._probe is not None and self._probe.is_alive():
            return "the Ray cluster does not answer (a probe is still waiting)"
        node_id = _local_node_id()
        out: list[str | None] = []

        def probe() -> None:
            try:
                nodes = ray.nodes()
            except Exception as exc:  # noqa: BLE001
                out.append(f"the Ray cluster does not answer: {describe_error(exc)[:300]}")
                return
            mine = [n for n in nodes if n.get("NodeID") == node_id]
            if node_id and mine and not mine[0].get("Alive", False):
                out.append(f"this driver's Ray node {node_id[:12]} is dead")
            else:
                out.append(None)

        self._probe = threading.Thread(target=probe, name="nursery-ray-probe", daemon=True)
        t0 = time.monotonic()
        self._probe.start()
        self._probe.join(PROBE_TIMEOUT_S)
        if not out:
            return f"the Ray cluster does not answer within {time.monotonic() - t0:.0f} s"
        return out[0]

    def recover(self) -> None:
        """Shuts the broken Ray connection down (and a local cluster's remaining
        processes) and starts a local cluster again, or joins ``RAY_ADDRESS`` again.
        Raises if Ray cannot be started or joined."""
        self.close()
        try:
            ray.shutdown()
        except Exception as exc:  # noqa: BLE001 - whatever is left of it
            log.warning("ray.shutdown: %s", exc)
        init_ray(self.settings)
        self._warm_cluster()


class RayStream:
    """One launched experiment: ``poll()`` for its next message; ``cancel()`` stops it.

    Args:
        gen: the task's ``ObjectRefGenerator`` (what :meth:`RayLauncher.wait` waits on).
        node_id: the driver's node, to tell a lost cluster from a lost task.
    """

    def __init__(self, gen: Any, node_id: str | None = None) -> None:
        self.generator = gen
        self._node_id = node_id

    def poll(self) -> StreamMessage | None:
        """The next message if it has arrived, :class:`End` once the task returned,
        else None, without waiting. Raises the task's error (:class:`ClusterLost` when
        its cluster is gone)."""
        try:
            try:
                # Ray's non-blocking next(): a nil ref when nothing has arrived yet
                ref = self.generator._next_sync(timeout_s=0)
            except StopIteration:
                return End()
            if ref.is_nil():
                return None
            return ray.get(ref)
        except ray.exceptions.RayError as exc:
            if cluster_error(exc, self._node_id):
                raise ClusterLost(describe_error(exc)) from exc
            raise

    def cancel(self) -> None:
        try:
            ray.cancel(self.generator, force=True)
        except Exception as exc:  # noqa: BLE001 - already finished or gone
            log.debug("cancel: %s", exc)


def describe_error(exc: BaseException) -> str:
    """A one-line reason for a failed launch (the kind of error and its message)."""
    name = type(exc).__name__
    cause = getattr(exc, "cause", None)
    if cause is not None and not isinstance(cause, type(exc)):
        text = f"{name}: {type(cause).__name__}: {cause}"
    else:
        text = f"{name}: {exc}"
    text = " ".join(text.split())
    return text[:2000]


@ray.remote(num_cpus=1, max_retries=2)
def replay_task(
    spec: dict[str, Any],
    params: list[float],
    checkpoint_before: bytes | None,
    noise_sigma: float,
    noise_seed: int,
) -> dict[str, Any]:
    """Replays one trial (the noise retest) and returns the replay's result as a dict."""
    import dataclasses

    import torch

    torch.set_num_threads(1)
    from workers.experiment import replay_trial
    from workers.spec import ExperimentSpec

    es = ExperimentSpec.from_dict(dict(spec)).validate()
    res = replay_trial(es, params, checkpoint_before, noise_sigma, noise_seed)
    return res.to_dict() if hasattr(res, "to_dict") else dataclasses.asdict(res)
