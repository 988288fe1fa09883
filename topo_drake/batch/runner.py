"""The batch driver: Ray start-up, scheduling, writing runs as they finish, Ctrl-C.

Without an address the driver starts Ray's local runtime in this process (``num_cpus``
cores, a small object store, no dashboard) and shuts it down at the end; with one
(``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``) it joins that cluster. It keeps
``cluster CPUs + 2`` object runs in flight: a run's ``prepare_run`` task, then one
``grasp_item`` task per start pose as soon as its targets are known, so every core has work
whether an object has 255 targets or 9. Only the driver writes the dataset, one complete run
at a time (``Dataset.write_run``); an interrupt (Ctrl-C, SIGTERM) cancels the tasks in
flight and loses only their runs.
"""

from __future__ import annotations

import fcntl
import logging
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from topo_drake.batch.dataset import Dataset, run_id
from topo_drake.batch.progress import Progress
from topo_drake.batch.rows import grasps_data, hypothesis_row, object_row, options_digest
from topo_drake.batch.tasks import BatchOptions, grasp_item, one_line, prepare_run
from topo_drake.errors import ParameterError, TopoDrakeError

log = logging.getLogger(__name__)

#: Exit status of a batch in which some object failed (0: every object ran; 2: bad arguments).
EXIT_SOME_FAILED = 3
#: Object store of the local runtime (MB): runs in flight hold a few MB each.
DEFAULT_OBJECT_STORE_MB = 256


@dataclass
class BatchSummary:
    """What a batch did: runs by status (this batch and skipped ones), hypotheses computed,
    wall seconds of the scheduling loop, hypotheses per minute, interrupted."""

    total: int = 0
    skipped: int = 0
    status: dict = field(default_factory=dict)
    hypotheses: int = 0
    seconds: float = 0.0
    interrupted: bool = False

    @property
    def rate(self) -> float:
        return 60.0 * self.hypotheses / self.seconds if self.seconds > 0 else 0.0

    @property
    def exit_status(self) -> int:
        return EXIT_SOME_FAILED if self.status.get("failed", 0) else 0


def start_ray(address: str | None, cpus: int | None, object_store_mb: int | None) -> None:
    """Join the cluster at ``address`` or start the local runtime."""
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if not address:  # Ray runs its workers at nice 15; the local runtime's are this command's own work
        os.environ.setdefault("RAY_worker_niceness", "0")
    common = {"logging_level": logging.WARNING, "log_to_driver": False}
    try:
        if address:
            # the driver's topo_drake goes to the cluster with the job: its workers run this version
            import topo_drake

            env = {k: os.environ[k] for k in ("TOPO_DRAKE_DRAKE_MODELS",) if k in os.environ}
            runtime_env = {
                "py_modules": [os.path.dirname(topo_drake.__file__)],
                **({"env_vars": env} if env else {}),
            }
            try:
                ray.init(address=address, runtime_env=runtime_env, **common)
            except ConnectionAbortedError:  # a Ray Client head whose server for this client died
                if not address.startswith("ray://"):
                    raise
                log.warning("the Ray Client server could not start this client's session; trying once more")
                ray.shutdown()
                ray.init(address=address, runtime_env=runtime_env, **common)
        else:
            from topo_drake.workers import default_workers

            local = {
                "num_cpus": cpus or default_workers(),
                "include_dashboard": False,
                "object_store_memory": int((object_store_mb or DEFAULT_OBJECT_STORE_MB) * 1024**2),
            }
            try:
                ray.init(**local, **common)
            except Exception:  # noqa: BLE001 - Ray waits 30 s for its raylet, which a loaded machine can miss
                log.warning("Ray's local runtime did not start in time; trying once more")
                ray.shutdown()
                ray.init(**local, **common)
    except Exception as exc:  # noqa: BLE001 - any start-up failure of Ray is reported in one line
        where = f"the Ray cluster at {address}" if address else "Ray's local runtime"
        raise TopoDrakeError(f"cannot start or join {where}: {one_line(exc)}") from None


class _Run:
    """One object run in flight."""

    def __init__(self, job, seed: int, meta_ref, work_ref):
        self.job, self.seed, self.meta_ref, self.work_ref = job, seed, meta_ref, work_ref
        self.meta = None
        self.pending: set = set()
        self.results: list[dict] = []
        self.error = ""
        self.t0 = time.perf_counter()

    @property
    def id(self) -> str:
        return run_id(self.job.object_id, self.seed)


def lock_dataset(dataset: Dataset):
    """An exclusive lock on the dataset folder (released when the returned file closes)."""
    handle = open(dataset.root / ".lock", "w")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise ParameterError(f"another batch is writing {dataset.root}") from None
    return handle


def run_batch(
    jobs,
    opts: BatchOptions,
    out: str | Path,
    *,
    seeds: int = 1,
    address: str | None = None,
    force: bool = False,
    progress: str = "lines",
    cpus: int | None = None,
    object_store_mb: int | None = None,
    argv: list[str] | None = None,
) -> BatchSummary:
    """Run every (job, seed) not yet in the dataset at ``out``; see the module doc.

    progress: "bar" (tqdm on stderr), "lines" (a line per finished run) or "off".
    """
    from topo_drake import __version__
    from topo_drake.report import write_json
    from topo_drake.scenario import load_scenario, scenario_for

    scenario = load_scenario(scenario_for(opts.hand, opts.scenario))
    options_sha, options_text = options_digest(opts, scenario)
    dataset = Dataset(out)
    dataset.create()
    lock = lock_dataset(dataset)
    summary = BatchSummary()
    try:
        dataset.clean()
        done = {} if force else dataset.done_runs()
        todo = []
        for job in jobs:
            for seed in range(seeds):
                prev = done.get(run_id(job.object_id, seed))
                if prev is not None and prev[:2] == (job.input_sha256, options_sha):
                    summary.skipped += 1
                    summary.status[prev[2]] = summary.status.get(prev[2], 0) + 1
                else:
                    todo.append((job, seed))
        summary.total = len(todo) + summary.skipped
        if todo:
            start_ray(address, cpus, object_store_mb)
            try:
                _schedule(
                    todo,
                    opts,
                    scenario,
                    options_sha,
                    options_text,
                    dataset,
                    summary,
                    Progress(progress, len(todo), skipped=summary.skipped),
                )
            except Exception as exc:  # noqa: BLE001 - Ray itself failed (a lost cluster, code it cannot import)
                log.debug("the batch stopped", exc_info=True)
                left = summary.total - sum(summary.status.values())
                raise TopoDrakeError(
                    f"the batch stopped with {left} runs left (the finished ones are kept): {one_line(exc)}"
                ) from None
            finally:
                import ray

                ray.shutdown()
        write_json(
            dataset.root / "batch.json",
            {
                "version": __version__,
                "argv": argv,
                "options": options_text,
                "options_sha256": options_sha,
                "seeds": seeds,
                "address": address or "local",
                "runs": summary.total,
                "skipped": summary.skipped,
                "status": summary.status,
                "hypotheses": summary.hypotheses,
                "seconds": summary.seconds,
                "hypotheses_per_minute": summary.rate,
                "interrupted": summary.interrupted,
            },
        )
    finally:
        lock.close()
    return summary


def _schedule(todo, opts, scenario, options_sha, options_text, dataset, summary, progress) -> None:
    import ray

    prepare = ray.remote(num_cpus=1, max_retries=2)(prepare_run).options(num_returns=2)
    grasp = ray.remote(num_cpus=1, max_retries=2)(grasp_item)
    window = int(ray.cluster_resources().get("CPU", 1)) + 2
    queue = list(reversed(todo))
    runs: dict = {}  # ref -> _Run (meta refs and hypothesis refs)
    in_flight: list[_Run] = []
    t0 = time.perf_counter()
    try:
        while queue or in_flight:
            while queue and len(in_flight) < window:
                job, seed = queue.pop()
                try:
                    data = job.read_bytes()
                except OSError as exc:
                    job, data = replace(job, error=f"cannot read {job.source}: {exc.strerror or exc}"), None
                meta_ref, work_ref = prepare.remote(job, data, seed, opts, scenario)
                run = _Run(job, seed, meta_ref, work_ref)
                runs[meta_ref] = run
                in_flight.append(run)
            ready, _ = ray.wait(list(runs), num_returns=1, timeout=1.0)
            for ref in ready:
                run = runs.pop(ref)
                if ref == run.meta_ref:
                    _prepared(run, ref, grasp, opts, scenario, options_sha, runs, progress)
                else:
                    run.pending.discard(ref)
                    _hypothesis_done(run, ref)
                    progress.hypothesis_done()
                    summary.hypotheses += 1
                if run.meta is not None and not run.pending:
                    status = _finish(run, opts, scenario, options_sha, options_text, dataset)
                    summary.status[status] = summary.status.get(status, 0) + 1
                    in_flight.remove(run)
                    progress.run_done(
                        run.id, status, len(run.results), run.error or run.meta.get("error", "")
                    )
            progress.tick()
    except KeyboardInterrupt:
        summary.interrupted = True
        for ref in list(runs):
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - a task that already finished cannot be cancelled
                pass
    finally:
        summary.seconds = time.perf_counter() - t0
        progress.close()


def _prepared(run: _Run, ref, grasp, opts, scenario, options_sha: str, runs: dict, progress) -> None:
    import ray

    try:
        run.meta = ray.get(ref)
    except Exception as exc:  # noqa: BLE001 - the task or its worker failed for good
        run.meta = {"status": "failed", "error": one_line(getattr(exc, "cause", None) or exc), "seconds": {}}
        progress.planned(0)
        return
    if run.meta["status"] != "ok":
        progress.planned(0)
        return
    key = f"{options_sha[:16]}:{run.id}:{time.time_ns()}"  # the worker cache's key of this run
    for item in run.meta["items"]:
        h = grasp.remote(key, [run.work_ref], item, opts, scenario)
        run.pending.add(h)
        runs[h] = run
    progress.planned(len(run.meta["items"]))


def _hypothesis_done(run: _Run, ref) -> None:
    import ray

    try:
        res = ray.get(ref)
    except Exception as exc:  # noqa: BLE001 - the task or its worker failed for good
        res = {"error": one_line(getattr(exc, "cause", None) or exc)}
    if "error" in res:
        run.error = run.error or f"a start pose failed: {res['error']}"
    else:
        run.results.append(res)


def _finish(run: _Run, opts, scenario, options_sha, options_text, dataset: Dataset) -> str:
    """Write one finished run; returns its status."""
    meta, job = run.meta, run.job
    wall = time.perf_counter() - run.t0
    status, error = meta["status"], run.error or meta.get("error", "")
    grasps, summ, rows, path = None, None, [], ""
    if status == "ok" and run.error:
        status = "failed"
    if status == "ok":
        grasps, summ = grasps_data(job, run.seed, meta, run.results, opts, wall)
        rows = [
            hypothesis_row(job, run.seed, options_sha, r)
            for r in sorted(run.results, key=lambda r: (r["hypothesis"].loop, r["hypothesis"].segment))
        ]
        path = str(dataset.grasps_path(run.id).relative_to(dataset.root))
    results = run.results if status == "ok" else []
    row = object_row(
        job, run.seed, options_sha, options_text, meta, results, status, error, opts, path, summ, wall
    )
    dataset.write_run(run.id, row, rows, grasps)
    return status


def progress_mode(quiet: bool) -> str:
    """The progress display for this terminal: off with --quiet, a bar on a terminal, else lines."""
    if quiet:
        return "off"
    return "bar" if sys.stderr.isatty() else "lines"
