"""`sweep --scheduler ADDRESS`: the chunks of a planned sweep on a Dask cluster (dask.distributed).

An optional dependency of the CLI only (the extension never imports this module).  The process
that runs the sweep stays the only writer of the sweep folder: it sends the spec and the predictor
to every worker once (``Client.scatter``), the workers compute whole chunks
(``core.review.sweep.chunk_csv``) and hand back their CSV bytes, and this process writes each
chunk file atomically as it arrives.  So the workers need neither the folder nor a shared file
system, only this package importable; and, as with ``--jobs``:

* resumable: only chunks without a finished file are sent; an interrupted run keeps every chunk
  already written and a second run does the rest;
* a worker that dies mid-chunk (killed, out of memory, its machine lost) loses nothing: the
  scheduler gives its chunk to another worker, the chunk is computed again from the start and
  written once (Dask's ``allowed-failures``, 3 by default, bounds how often one chunk may kill
  its worker before the sweep stops with the chunk's number);
* byte-identical CSV to ``--jobs 1``: the same code computes the same chunks.

At most ``2 x`` the cluster's worker threads chunks are in flight at once (at least 4), so the
memory of this process stays flat in the grid size.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from typing import Any

from ..core.review import sweep as core_sweep

_cache: dict[str, Any] = {}
"""Per worker process: the predictor last loaded (by digest), so it is parsed once, not per chunk."""


def compute_chunk(spec: dict[str, Any], predictor_npz: bytes, digest: str, stamp: str,
                  chunk: int) -> tuple[int, bytes]:
    """Run on a worker: one chunk's file bytes under the plan's stamp (``core.review.sweep.chunk_csv``)."""
    import io

    if _cache.get("digest") != digest:
        from ..core.map.motion_map import limit_blas_threads

        limit_blas_threads(1)  # one BLAS thread per worker thread: small matrices, many workers
        _cache["predictor"] = core_sweep.load_predictor(io.BytesIO(predictor_npz))
        _cache["digest"] = digest
    sweep_spec = core_sweep.SweepSpec.from_dict(spec)
    return chunk, core_sweep.chunk_csv(sweep_spec, _cache["predictor"], chunk, stamp)


class DaskUnavailableError(RuntimeError):
    """dask.distributed is not installed, or the scheduler cannot be reached; the message says which."""


def connect(address: str, timeout: float = 10.0) -> Any:
    """A dask.distributed Client on the scheduler at ``address`` (tcp://host:port)."""
    try:
        from distributed import Client
    except ImportError:
        raise DaskUnavailableError("--scheduler needs dask.distributed, an optional dependency of the CLI "
                              "(pip install distributed)") from None
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise DaskUnavailableError(f"--scheduler {address}: cannot reach the Dask scheduler ({exc})") \
            from None


def run_dask(
    out_dir: str,
    client: Any,
    progress: Callable[[int, int, int, int], None] | None = None,
    chunks: Sequence[int] | None = None,
) -> int:
    """Run the pending chunks of the sweep planned in ``out_dir`` on ``client``'s cluster.

    Returns the number of designs done; progress(chunks done, chunks, designs done, designs) after
    every chunk written, as ``core.review.sweep.run_local``.  A chunk whose computation fails
    stops the sweep (the chunks already written stay) with a SweepError naming it.
    """
    from distributed import as_completed

    spec = core_sweep.load_spec(out_dir)
    todo = [k for k in (chunks if chunks is not None else range(spec.chunks))
            if not os.path.exists(core_sweep.chunk_path(out_dir, k))]
    total = spec.chunks
    done_chunks = total - len(core_sweep.pending_chunks(spec, out_dir))
    finished = [k for k in range(total) if os.path.exists(core_sweep.chunk_path(out_dir, k))]
    done_designs = sum(len(spec.chunk_range(k)) for k in finished)
    if progress:
        progress(done_chunks, total, done_designs, spec.count)
    if not todo:
        return 0
    with open(core_sweep.predictor_path(out_dir), "rb") as fh:
        predictor_npz = fh.read()
    digest = hashlib.sha256(predictor_npz).hexdigest()
    stamp = core_sweep.plan_stamp(out_dir)  # every chunk carries it; the merge checks it
    spec_dict = spec.to_dict()
    spec_f, pred_f = client.scatter([spec_dict, predictor_npz], broadcast=True, hash=False)
    threads = sum(client.nthreads().values()) or 1
    window = max(4, 2 * threads)
    pending = iter(todo)

    live: dict[Any, int] = {}

    def submit(k: int) -> Any:
        fut = client.submit(compute_chunk, spec_f, pred_f, digest, stamp, k,
                            key=f"ingress-chunk-{digest[:12]}-{k}",
                            pure=False, retries=0)
        live[fut] = k
        return fut

    flight = as_completed([submit(k) for _, k in zip(range(window), pending)], loop=client.loop)
    new = 0
    try:
        for fut in flight:
            k = live.pop(fut)
            try:
                chunk, data = fut.result()
            except Exception as exc:  # a task's own error or a KilledWorker: name the chunk
                raise core_sweep.SweepError(
                    f"{out_dir}: chunk {k} failed on the Dask cluster ({type(exc).__name__}: {exc}); "
                    "the chunks already written stay, run again to resume"
                ) from None
            fut.release()
            core_sweep.write_chunk(out_dir, chunk, data)
            n = len(spec.chunk_range(chunk))
            new += n
            done_chunks += 1
            done_designs += n
            if progress:
                progress(done_chunks, total, done_designs, spec.count)
            nxt = next(pending, None)
            if nxt is not None:
                flight.add(submit(nxt))
    finally:
        for fut in live:
            fut.cancel()
        client.cancel([spec_f, pred_f])
    return new
