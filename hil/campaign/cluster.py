"""Run a campaign's flights on an existing Dask distributed cluster (``--scheduler``).

Needs the optional ``cluster`` extra (``distributed``), imported only here. The workers
run the same ``fly_flight`` as the local pool, so flight i gives the same result on a
cluster as on this machine. What a worker needs: rocket-hil installed (same version),
and the rocket file's motor file at the same path as here (the rocket file's data itself
travels with the campaign).

Every wait on the cluster is bounded. Before a client is made, the peer is asked who it
is within ``CONNECT_TIMEOUT_S`` (the TCP connection) and ``HANDSHAKE_TIMEOUT_S`` (Dask's
handshake and its identity): a peer that accepts and never answers, answers garbage or
is not a Dask scheduler is one line, exit 2. Each request after that (the client's own
handshake, the campaign sent to the workers, a result fetched, the cancel and close)
gets ``REPLY_TIMEOUT_S``; while no flight comes back, the scheduler is asked every
``POLL_S`` whether it is still there. A scheduler that does not answer, or has had no
worker for ``NO_WORKER_S``, ends the campaign (exit 1) with the finished flights kept.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator

from hil.campaign.result import Result
from hil.campaign.runner import fly_flight
from hil.campaign.spec import Campaign
from hil.errors import UserError

CHUNK = 8  # flights per task: one task's scheduling cost is spread over several flights
CONNECT_TIMEOUT_S = 10.0  # the TCP connection to the scheduler (Dask retries within it)
HANDSHAKE_TIMEOUT_S = 10.0  # Dask's handshake and the scheduler's identity
REPLY_TIMEOUT_S = 30.0  # any one request to the cluster once it has answered
WORKER_WAIT_S = 30.0  # for a first worker to join
POLL_S = 10.0  # no flight back for this long: ask the scheduler whether it is there
NO_WORKER_S = 120.0  # a scheduler with no worker for this long: the campaign ends


class ClusterLost(UserError):
    """The cluster stopped answering mid-campaign (or lost every worker): the campaign
    ends with what finished, kept in ``--out``, as when a local worker dies."""

    exit_code = 1


def fly_chunk(campaign: Campaign, indices: list[int]) -> list[Result]:
    """Fly several flights in one task."""
    return [fly_flight(campaign, i) for i in indices]


def run_on_cluster(campaign: Campaign, indices: list[int], address: str) -> Iterator[Result]:
    """Results of ``indices`` as the cluster at ``address`` finishes them (any order)."""
    if not indices:
        return
    try:
        from distributed import Client
    except ImportError:
        raise UserError(
            f"--scheduler {address}: needs Dask distributed: pip install 'rocket-hil[cluster]'"
        ) from None
    where = f"--scheduler {address}"
    probe(address)
    client = _within(
        CONNECT_TIMEOUT_S + REPLY_TIMEOUT_S,
        f"{where}: the scheduler did not complete the client's connection",
        lambda: Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False),
        exit_code=2,
    )
    futures: list = []
    try:
        _first_worker(client, where)
        shared = _within(
            REPLY_TIMEOUT_S,
            f"{where}: the campaign could not be sent to the workers",
            lambda: client.scatter(campaign, broadcast=True),
        )
        chunks = [indices[k : k + CHUNK] for k in range(0, len(indices), CHUNK)]
        futures = [client.submit(fly_chunk, shared, c, pure=False) for c in chunks]
        yield from _results(client, futures, where)
    finally:
        _quietly(lambda: client.cancel(futures) if futures else None)
        _quietly(lambda: client.close(timeout=REPLY_TIMEOUT_S))


def probe(address: str) -> dict:
    """The scheduler's identity, asked on a connection of its own within the connect and
    handshake timeouts; UserError (exit 2) for a peer that is not reachable, does not
    answer, answers garbage or is not a Dask scheduler."""
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    where = f"--scheduler {address}"
    args = Security().get_connection_args("client")

    async def ask() -> object:
        comm = await asyncio.wait_for(
            connect(address, timeout=CONNECT_TIMEOUT_S, **args),
            CONNECT_TIMEOUT_S + HANDSHAKE_TIMEOUT_S,
        )
        try:
            await asyncio.wait_for(
                comm.write({"op": "identity", "reply": True}), HANDSHAKE_TIMEOUT_S
            )
            return await asyncio.wait_for(comm.read(), HANDSHAKE_TIMEOUT_S)
        finally:
            comm.abort()

    try:
        info = asyncio.run(ask())
    except TimeoutError:
        raise UserError(
            f"{where}: accepted the connection but did not answer Dask's handshake (waited "
            f"{CONNECT_TIMEOUT_S + HANDSHAKE_TIMEOUT_S:g} s); is it a Dask scheduler?"
        ) from None
    except OSError as exc:
        raise UserError(f"{where}: cannot reach the scheduler ({exc})") from None
    except Exception as exc:  # whatever decoding a stranger's bytes raised
        raise UserError(
            f"{where}: not a Dask scheduler (its answer to the handshake is not Dask's: "
            f"{type(exc).__name__}: {str(exc)[:80]})"
        ) from None
    kind = info.get("type") if isinstance(info, dict) else None
    if kind != "Scheduler":
        what = f"a Dask {kind}" if isinstance(kind, str) else "a peer whose identity is not Dask's"
        raise UserError(f"{where}: {what}, not a Dask scheduler")
    return info


def _first_worker(client, where: str) -> None:
    """Wait (at most ``WORKER_WAIT_S``) for a worker to join, each ask bounded."""
    import time

    deadline = time.monotonic() + WORKER_WAIT_S
    while not _workers(client, where, exit_code=2):
        if time.monotonic() > deadline:
            raise UserError(f"{where}: no worker joined the scheduler within {WORKER_WAIT_S:g} s")
        threading.Event().wait(min(1.0, WORKER_WAIT_S))


def _workers(client, where: str, exit_code: int = 1) -> int:
    """How many workers the scheduler has; it must answer within ``REPLY_TIMEOUT_S``."""
    try:
        info = client.sync(client.scheduler.identity, callback_timeout=REPLY_TIMEOUT_S)
    except TimeoutError:
        raise _lost(where, f"did not answer within {REPLY_TIMEOUT_S:g} s", exit_code) from None
    except Exception as exc:
        raise _lost(where, f"did not answer ({type(exc).__name__}: {exc})", exit_code) from None
    workers = info.get("workers") if isinstance(info, dict) else None
    return len(workers) if isinstance(workers, dict) else 0


def _results(client, futures: list, where: str) -> Iterator[Result]:
    """The flights of each task as it finishes; the scheduler asked after each quiet
    ``POLL_S``."""
    import time

    from distributed import wait

    pending = set(futures)
    no_worker_since = None
    while pending:
        try:
            with client.as_current():  # (wait() takes the current client, not set globally)
                done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            if _workers(client, where):
                no_worker_since = None
            elif no_worker_since is None:
                no_worker_since = time.monotonic()
            elif time.monotonic() - no_worker_since > NO_WORKER_S:
                raise _lost(where, f"has had no worker for {NO_WORKER_S:g} s") from None
            continue
        for future in done:
            if future.status != "finished":
                why = future.status
                if why == "error":
                    exc = future.exception(timeout=REPLY_TIMEOUT_S)
                    why = f"a task failed on a worker: {type(exc).__name__}: {exc}"
                raise _lost(where, f"lost a task ({why})")
            yield from _within(
                REPLY_TIMEOUT_S,
                f"{where}: a finished task's flights could not be fetched",
                lambda f=future: f.result(),
            )


def _lost(where: str, what: str, exit_code: int = 1) -> UserError:
    if exit_code != 1:
        return UserError(f"{where}: the scheduler {what}")
    return ClusterLost(
        f"{where}: the scheduler {what}; the flights that finished are kept in --out DIR, "
        "and the same command resumes from them"
    )


def _within(seconds: float, what: str, fn: Callable, exit_code: int = 1):
    """``fn()`` on a thread of its own, given ``seconds`` (a Dask call that does not take a
    timeout of its own); its exception raised here. Past the time: ClusterLost (or a
    UserError with ``exit_code`` 2), the call left behind on its (daemon) thread."""
    box: dict = {}

    def call() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed to the caller
            box["error"] = exc

    t = threading.Thread(target=call, daemon=True, name="rocket-hil-cluster-call")
    t.start()
    t.join(seconds)
    if t.is_alive():
        text = f"{what} within {seconds:g} s"
        if exit_code != 1:
            raise UserError(text)
        raise ClusterLost(
            f"{text}; the flights that finished are kept in --out DIR, and the same command "
            "resumes from them"
        )
    if "error" in box:
        err = box["error"]
        if isinstance(err, UserError):
            raise err
        cls = UserError if exit_code != 1 else ClusterLost
        raise cls(f"{what}: {type(err).__name__}: {str(err)[:120]}") from None
    return box.get("value")


def _quietly(fn: Callable) -> None:
    """A last call to a cluster that may be gone: bounded, its failure ignored."""
    try:
        _within(REPLY_TIMEOUT_S, "cleanup", fn)
    except UserError:
        pass
