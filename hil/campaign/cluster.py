"""Run a campaign's flights on an existing Dask distributed cluster (``--scheduler``).

Needs the optional ``cluster`` extra (``distributed``), imported only here. The workers
run the same ``fly_flight`` as the local pool, so flight i gives the same result on a
cluster as on this machine. What a worker needs: rocket-hil installed (same version),
and the rocket file's motor file at the same path as here (the rocket file's data itself
travels with the campaign).
"""

from __future__ import annotations

from collections.abc import Iterator

from hil.campaign.runner import Result, fly_flight
from hil.campaign.spec import Campaign
from hil.errors import UserError

CHUNK = 8  # flights per task: one task's scheduling cost is spread over several flights
CONNECT_TIMEOUT_S = 10.0


def fly_chunk(campaign: Campaign, indices: list[int]) -> list[Result]:
    """Fly several flights in one task."""
    return [fly_flight(campaign, i) for i in indices]


def run_on_cluster(campaign: Campaign, indices: list[int], address: str) -> Iterator[Result]:
    """Results of ``indices`` as the cluster at ``address`` finishes them (any order)."""
    if not indices:
        return
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UserError(
            f"--scheduler {address}: needs Dask distributed: pip install 'rocket-hil[cluster]'"
        ) from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise UserError(f"--scheduler {address}: cannot reach the scheduler ({exc})") from None
    with client:
        if not client.scheduler_info().get("workers"):
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        shared = client.scatter(campaign, broadcast=True)
        chunks = [indices[k : k + CHUNK] for k in range(0, len(indices), CHUNK)]
        futures = [client.submit(fly_chunk, shared, c, pure=False) for c in chunks]
        try:
            for future in as_completed(futures):
                yield from future.result()
        finally:
            client.cancel(futures)
