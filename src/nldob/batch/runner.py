"""Running a batch's jobs on Dask: a ``LocalCluster`` by default, or an existing cluster by its address.

:func:`connect` gives a ``distributed.Client``: the one passed in (left open),
one connected to ``--scheduler tcp://HOST:PORT`` within
:data:`SCHEDULER_TIMEOUT` seconds (an address that refuses, never answers or
is not a scheduler is refused in one line after at most that; closed at the
end; the cluster itself is never shut down), or a ``LocalCluster`` of ``workers``
processes with one thread each, on the loopback interface, without a
dashboard (:func:`local_cluster`; closed at the end). Worker processes are used because the
observers run Python per sample, which holds the interpreter lock.

:func:`run_jobs` submits one task per log (or, with segments, a plan task, a
task per segment and a stitch task depending on them), and reports each log's
:class:`~nldob.batch.tasks.Outcome` as soon as its last task completes. An
exception a task lets out (a worker that died, a log that could not be
planned) becomes that log's ``failed`` outcome; the other logs go on.
"""

from __future__ import annotations

import contextlib
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence

from distributed import Client, Future, LocalCluster, as_completed

from nldob.batch.tasks import Job, Outcome, estimate_file, estimate_segment, failure, plan_segments, stitch_segments
from nldob.exceptions import InvalidParameterError

#: Seconds to wait for a ``--scheduler`` to connect and answer.
SCHEDULER_TIMEOUT = 20.0


@contextlib.contextmanager
def connect(client: Client | None = None, scheduler: str | None = None, workers: int = 1) -> Iterator[Client]:
    """A client for the batch (see the module docstring); never shuts an existing cluster down."""
    if client is not None:
        yield client
        return
    if scheduler is not None:
        remote = _connected(scheduler)
        try:
            yield remote
        finally:
            remote.close()  # type: ignore[no-untyped-call]  # the connection only: the cluster keeps running
        return
    with local_cluster(workers) as cluster, Client(cluster) as local:  # type: ignore[no-untyped-call]
        yield local


def _connected(scheduler: str) -> Client:
    """A client of ``scheduler``, or a one-line refusal after at most :data:`SCHEDULER_TIMEOUT` seconds.

    distributed's own ``timeout`` does not bound the handshake with a peer that accepts and never
    answers, so the client is made in a daemon thread that is waited for no longer than that.
    """
    made: list[Client] = []
    errors: list[BaseException] = []

    def attempt() -> None:
        try:
            made.append(Client(scheduler, timeout=SCHEDULER_TIMEOUT))  # type: ignore[no-untyped-call]
        except BaseException as error:  # handed to the waiting thread
            errors.append(error)

    thread = threading.Thread(target=attempt, name="nldob-connect", daemon=True)
    thread.start()
    thread.join(SCHEDULER_TIMEOUT + 1.0)
    if made:
        return made[0]
    error = errors[0] if errors else None
    if error is not None and not isinstance(error, OSError | ValueError | TypeError):
        raise error
    reason = "no answer" if error is None else (" ".join(str(error).split())[:200] or type(error).__name__)
    raise InvalidParameterError(
        f"cannot connect to the Dask scheduler at {scheduler} within {SCHEDULER_TIMEOUT:g} s: {reason}"
    ) from error


def local_cluster(workers: int, processes: bool = True) -> LocalCluster:
    """A ``LocalCluster`` of ``workers`` (processes, or threads of this process), one thread each, on loopback.

    No dashboard; the scheduler's HTTP routes (health, metrics) listen on
    127.0.0.1 at a free port, not on the default 8787, which another cluster may hold.
    """
    return LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=workers,
        threads_per_worker=1,
        processes=processes,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
    )


def run_jobs(
    client: Client,
    jobs: Sequence[Job],
    segments: int,
    tolerance: float,
    done: Callable[[int, Outcome], None],
) -> None:
    """Run every job; call ``done(index, outcome)`` as each log finishes (in completion order)."""
    token = uuid.uuid4().hex[:8]
    finals: dict[Future[Outcome], int] = {}
    for index, job in enumerate(jobs):
        key = f"nldob-{token}-{index}"
        if segments <= 1:
            finals[client.submit(estimate_file, job, key=key, pure=False)] = index
            continue
        plan = client.submit(plan_segments, job, segments, tolerance, key=f"{key}-plan", pure=False)
        parts = [
            client.submit(estimate_segment, job, plan, i, key=f"{key}-segment-{i}", pure=False) for i in range(segments)
        ]
        finals[client.submit(stitch_segments, job, plan, parts, key=key, pure=False)] = index
    for future in as_completed(list(finals)):  # type: ignore[no-untyped-call]
        index = finals[future]
        try:
            outcome = future.result()
        except Exception as error:  # a worker died, or a task of the log raised: that log fails
            outcome = failure(jobs[index], error)
        done(index, outcome)
        future.release()
