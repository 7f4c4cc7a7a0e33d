"""A catching campaign: N seeded tosses, success rate and misses by mode (5.2).

The thesis reports a success rate of 70-80 %, 53 of 75 in one run with 14 in
a row, and every failure a ball that hit the hand or slipped through the
closing fingers (5.2). ``run_campaign`` measures the same numbers for a
policy of the twin.

Toss ``i`` of a campaign with seed ``S`` gets the toss seed
``toss_seed(S, i)``: the first 32-bit word of ``SeedSequence(S, spawn_key=(i,))``
(the i-th child of ``SeedSequence(S)``). The seed is a property of the index
only, so any toss can be replayed alone with ``activecatch catch --seed <toss
seed>``, and the results do not depend on the number of workers.

Backends: ``processes`` runs the tosses on W local processes; ``ray`` runs them
as Ray tasks, at most W at a time, on a local Ray instance of W CPUs or on the
Ray cluster at ``ray_address`` (every node with this package installed, e.g. the
same clone set up by ``activecatch.sh``): a campaign of many thousands of tosses
over several machines. A toss's result is a function of its seed alone, so both
give the same lines. An experiment of several runs (estimation-budget,
hand-tolerance, snatch-vs-catch) holds one ``backend_session`` around them all.

Files: ``results.jsonl`` gets one line per toss as soon as it finishes (a
crash loses nothing) and is rewritten in index order at the end;
``results.software.json``, written before the first line, names the software and
the worker function that write the lines (``writer``); ``summary.json`` is written
at the end. A stopped campaign goes on with ``resume``: the tosses whose lines are
in the file are kept, the rest run, and the file ends the same as a run that never
stopped. Lines written by other software (another source digest, Python, MuJoCo or
NumPy) or by another worker function are not resumed. The driver keeps the lines
on disk (``ResultLines``), so a campaign of millions of tosses needs little
memory on the machine that runs it. Wall-clock time is measured only to report
the simulation's speed (``sim_per_wall``, of the tosses run this time); no
result depends on it.
"""

from __future__ import annotations

import functools
import json
import math
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from activecatch.experiments import record
from activecatch.experiments.difficulty import difficulty, figure as difficulty_figure
from activecatch.experiments.record import write_summary
from activecatch.experiments.repeatability import repeatability

Z_95 = 1.959963984540054  # two-sided 95 % standard-normal quantile
POLICY_NAMES = ("thesis", "improved", "snatch")
BACKENDS = ("processes", "ray")
ERROR_MODE = "error"  # a toss whose simulation raised: counted as not caught


def toss_seed(seed: int, index: int) -> int:
    """Seed of toss ``index`` of a campaign with seed ``seed`` (non-negative ints)."""
    seed, index = int(seed), int(index)
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be non-negative, got seed={seed}, index={index}")
    return int(np.random.SeedSequence(seed, spawn_key=(index,)).generate_state(1, dtype=np.uint32)[0])


#: how a toss's seed follows from its run's seed and its index, as summaries state it
TOSS_SEED_RULE = "toss_seed(seed, i) = SeedSequence(seed, spawn_key=(i,)).generate_state(1, uint32)[0]"


class _LazySequence(Sequence):
    """A read-only sequence whose item ``i`` is made by ``_item(i)`` only when asked for;
    indexing (negative indices, slices, ``IndexError``) as a list's."""

    def _item(self, i: int):
        raise NotImplementedError

    def __getitem__(self, i):
        n = len(self)
        if isinstance(i, slice):
            return [self._item(j) for j in range(*i.indices(n))]
        j = int(i) + n if int(i) < 0 else int(i)
        if not 0 <= j < n:
            raise IndexError(f"index {i} out of range for {type(self).__name__} of {n}")
        return self._item(j)


class TossSeeds(_LazySequence):
    """The toss seeds of a run of ``tosses`` tosses with seed ``seed``: ``toss_seed`` of
    each index, drawn when asked for, so that a run of any length starts at once."""

    def __init__(self, seed: int, tosses: int):
        if int(tosses) <= 0:
            raise ValueError(f"tosses must be positive, got {tosses}")
        toss_seed(seed, 0)  # checks the seed
        self.seed, self.tosses = int(seed), int(tosses)

    def __len__(self) -> int:
        return self.tosses

    def _item(self, i: int) -> int:
        return toss_seed(self.seed, i)

    def __repr__(self) -> str:
        return f"TossSeeds(seed={self.seed}, tosses={self.tosses})"


def toss_seeds(seed: int, tosses: int) -> TossSeeds:
    """The toss seeds of a run of ``tosses`` tosses with seed ``seed`` (``TossSeeds``);
    ``ValueError`` unless ``tosses`` is positive and ``seed`` non-negative."""
    return TossSeeds(seed, tosses)


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials:
    (p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n), p = k/n."""
    k, n = int(k), int(n)
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n > 0, got k={k}, n={n}")
    p = k / n
    zz = z * z
    centre = (p + zz / (2 * n)) / (1 + zz / n)
    half = z * math.sqrt(p * (1 - p) / n + zz / (4 * n * n)) / (1 + zz / n)
    # at k = 0 and k = n the bound is exactly 0 or 1; keep rounding from moving it
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def longest_run(flags) -> int:
    """Longest run of consecutive True values (5.2: "a lengthy sequence of 14")."""
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return best


def check_policy(policy: str) -> str:
    if policy not in POLICY_NAMES:
        raise ValueError(f"policy must be one of {', '.join(POLICY_NAMES)}, got {policy!r}")
    return policy


# ----------------------------------------------------------------- workers
def init_worker() -> None:
    """Worker start-up: headless rendering before anything imports MuJoCo (the driver's choice
    of back end, if it made one)."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def init_pool_worker(driver_pid: int) -> None:
    """``init_worker`` for a local process pool's worker, which also leaves Ctrl-C to the driver
    (a terminal sends it to every process; the driver stops the pool) and ends once the driver
    is gone (killed), instead of waiting for work that will never come."""
    init_worker()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_end_with, args=(driver_pid,), name="end-with-driver", daemon=True).start()


def _end_with(driver_pid: int, poll_s: float = 1.0) -> None:
    while os.getppid() == driver_pid:  # an orphan's parent becomes another process
        time.sleep(poll_s)
    os._exit(1)


def catch_worker(seed: int, policy: str) -> dict:
    """One toss of a campaign: ``summarise(simulate_catch(seed, policy, record=False))``."""
    from activecatch.experiments.catch import simulate_catch, summarise

    return summarise(simulate_catch(seed, policy, record=False))


def _run_one(fn: Callable[[int, str], dict], index: int, seed: int, policy: str) -> dict:
    head = {"index": index, "toss_seed": seed}
    try:
        return {**head, **fn(seed, policy)}
    except Exception as err:  # one bad toss must not lose the campaign; it is recorded and counted
        return {**head, "seed": seed, "policy": policy, "caught": False, "failure_mode": ERROR_MODE,
                "error": f"{type(err).__name__}: {err}", "sim_seconds": 0.0}


class BackendError(ValueError):
    """A backend that cannot run here (Ray not installed, no cluster at the address)."""


def _import_ray():
    try:
        import ray
    except ImportError:
        raise BackendError("the ray backend needs Ray: pip install 'activecatch[campaign]' (or 'ray')") from None
    return ray


def _ray_task(fn: Callable[[int, str], dict], index: int, seed: int, policy: str) -> dict:
    init_worker()
    return _run_one(fn, index, seed, policy)


#: HTTP/2's client connection preface and an empty SETTINGS frame (RFC 9113, 3.4 and 6.5)
_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 0x4, 0, 0, 0, 0, 0])


def _answers_http2(sock: socket.socket) -> bool:
    """Whether the peer answers HTTP/2's connection preface with a SETTINGS frame on stream 0,
    as every gRPC server does (a Ray head node's GCS is one)."""
    sock.sendall(_HTTP2_PREFACE)
    header = b""
    while len(header) < 9:  # the first frame's header: length (3), type, flags, stream (4)
        chunk = sock.recv(9 - len(header))
        if not chunk:
            return False
        header += chunk
    return header[3] == 0x4 and int.from_bytes(header[5:9], "big") & 0x7FFFFFFF == 0


def _check_reachable(address: str, timeout: float = 3.0) -> None:
    """``BackendError`` unless a Ray head node answers at a ``host:port`` address: something
    must listen there and answer a gRPC connection (HTTP/2) as the head node's GCS does.
    Asked before ``ray.init``, which, pointed at nothing or at another service, retries for
    about 20 s and writes its own warnings to stderr before giving up. ``"auto"`` is left to
    Ray (it fails at once when no cluster was started on this machine), and so is the
    handshake of a cluster with TLS on (``RAY_USE_TLS``). Ray Client addresses (``ray://``)
    are refused: they need ``ray[client]``, which is not installed."""
    if address == "auto":
        return
    host, _, port = address.rpartition(":")
    if address.startswith("ray://") or not host or not port.isdigit():
        raise BackendError(f"a Ray address is 'auto' or the head node's host:port, got {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout) as sock:
            if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
                return
            try:
                grpc = _answers_http2(sock)
            except OSError:  # no answer within the timeout, or the connection dropped
                grpc = False
    except OSError as err:
        raise BackendError(f"no Ray cluster at {address!r}: {err.strerror or err}") from None
    if not grpc:
        raise BackendError(f"no Ray cluster at {address!r}: something listens there but does not answer "
                           f"as a Ray head node (no gRPC handshake)")


@contextmanager
def _ray_session(workers: int, address: str | None):
    """The Ray module, joined to the instance this process has already joined, else to the
    cluster at ``address`` (``"auto"``: the one ``ray start`` began on this machine), else to
    a local instance of ``workers`` CPUs; one started here is shut down at the end."""
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        if address:
            _check_reachable(address)
        where = {"address": address} if address else {"num_cpus": workers}
        try:
            ray.init(include_dashboard=False, log_to_driver=False, **where)
        except ConnectionError as err:
            raise BackendError(f"no Ray cluster at {address!r}: {err}") from None
        except (ValueError, RuntimeError) as err:  # e.g. a cluster of another Ray version
            raise BackendError(f"Ray could not start or join {address or 'a local instance'!r}: "
                               f"{str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _as_finished(start, wait_any, result, jobs: Iterable, limit: int):
    """``result`` of ``start(job)`` for every job, at most ``limit`` started and unfinished
    at a time, yielded as they finish. ``wait_any(pending)`` blocks until one is done and
    returns ``(done, still_pending)``. A long campaign so never queues all its
    tosses up front."""
    jobs = iter(jobs)
    pending: list = []
    while True:
        for job in jobs:
            pending.append(start(job))
            if len(pending) >= limit:
                break
        if not pending:
            return
        finished, pending = wait_any(pending)
        pending = list(pending)
        for handle in finished:
            yield result(handle)


def _ray_results(ray, fn: Callable[[int, str], dict], jobs: Iterable[tuple[int, int]], policy: str, workers: int):
    """``_run_one`` of every (index, seed) of ``jobs`` as Ray tasks of one CPU each, at most
    ``workers`` in flight, yielded as they finish."""
    task = ray.remote(num_cpus=1)(_ray_task)
    return _as_finished(lambda job: task.remote(fn, *job, policy), lambda refs: ray.wait(refs, num_returns=1),
                        ray.get, jobs, workers)


def backend_session(backend: str, workers: int, ray_address: str | None = None):
    """A context for one or more ``run_tosses`` calls on ``backend``: nothing for
    ``processes``; for ``ray``, ``_ray_session`` (the Ray module), which the calls inside
    join instead of each starting and stopping an instance of their own. An experiment
    of several runs enters it before writing anything, so that a bad backend
    (``ValueError``) or a cluster not found (``BackendError``) loses nothing."""
    if workers <= 0:
        raise ValueError(f"workers must be positive, got {workers}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if ray_address is not None and backend != "ray":
        raise ValueError("ray_address is for the ray backend")
    return _ray_session(workers, ray_address) if backend == "ray" else nullcontext()


def run_tosses(seeds: Sequence[int], policy: str, workers: int, results_path,
               fn: Callable[[int, str], dict] = catch_worker, progress: bool = True, desc: str | None = None,
               backend: str = "processes", ray_address: str | None = None, resume: bool = False) -> ResultLines:
    """Run ``fn(seed, policy)`` for every seed on ``workers`` processes ("spawn"
    context; one worker runs in this process), or with ``backend="ray"`` as Ray tasks,
    ``workers`` at a time (``_ray_results``, on the cluster at ``ray_address``). Each
    result line goes to ``results_path`` (JSON lines) as it arrives; at the end the file
    is rewritten in index order. Returns the results in index order, read from that
    file as they are asked for (``ResultLines``). ``fn`` must pickle
    (a module-level function, or a ``functools.partial`` of one) for both backends.

    ``resume``: keep the lines that an earlier run of the same seeds and policy left in
    ``results_path`` (it stopped, or had fewer tosses) and run only the tosses it lacks
    (``_earlier_lines``; its lines must state ``policy`` as ``fn``'s lines do, like
    ``catch_worker``'s). A file of another run, or one whose lines other software or
    another worker function wrote (``writer_path``), is a ``ResumeError``, before
    anything is written."""
    results_path = Path(results_path)
    me = writer(fn)
    with backend_session(backend, workers, ray_address) as ray:  # joined before anything is written
        earlier = _earlier_lines(results_path, seeds, policy) if resume else None
        if earlier is not None and earlier.where:
            _check_writer(results_path, me)
        results_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = writer_path(results_path).with_suffix(".tmp")
        tmp.write_text(json.dumps(me, indent=2))
        os.replace(tmp, writer_path(results_path))  # before the first line, whole or not at all
        return _run_and_write(seeds, policy, workers, results_path, fn, progress, desc, ray, earlier)


def writer_path(results_path) -> Path:
    """Where a run's ``writer`` record lies: ``results.jsonl`` -> ``results.software.json``."""
    return Path(results_path).with_suffix(".software.json")


def worker_name(fn) -> str:
    """``fn``'s module and qualified name, with a ``functools.partial``'s arguments: the
    same worker function gives the same name in every process and session."""
    if isinstance(fn, functools.partial):
        args = [repr(a) for a in fn.args] + [f"{k}={v!r}" for k, v in sorted(fn.keywords.items())]
        return f"{worker_name(fn.func)}({', '.join(args)})"
    return f"{getattr(fn, '__module__', None)}.{getattr(fn, '__qualname__', type(fn).__qualname__)}"


def writer(fn) -> dict:
    """What writes a run's lines: this process's ``record.software()`` and ``worker_name(fn)``."""
    return {"software": dict(record.software()), "worker": worker_name(fn)}


def _check_writer(results_path: Path, me: dict) -> None:
    """A ``ResumeError`` unless the earlier run's ``writer`` record says that the same
    software (``record.RESULT_DEFINING``) and worker function wrote its lines."""
    path = writer_path(results_path)
    try:
        earlier = json.loads(path.read_text())
        sw, worker = earlier["software"], earlier["worker"]
    except FileNotFoundError:
        raise ResumeError(f"{results_path} has no {path.name}, so nothing says which software wrote its lines; "
                          "start the run afresh") from None
    except (ValueError, KeyError, TypeError):
        raise ResumeError(f"{path} is not a record of the software that wrote {results_path.name}") from None
    differs = record.software_differences(sw, me["software"])
    if worker != me["worker"]:
        differs.append(f"worker {worker} against {me['worker']}")
    if differs:
        commit = sw.get("commit")
        by = f" (commit {commit[:12]}{', modified' if sw.get('modified') else ''})" if commit else ""
        raise ResumeError(f"{results_path}'s lines were written by other code{by}: {'; '.join(differs)}; "
                          "resume with that code, or start the run afresh")


class ResumeError(ValueError):
    """A results file that a resumed run cannot go on from (the lines of another run)."""


@dataclass
class EarlierLines:
    """What a resumed run keeps of its results file (``_earlier_lines``); by default nothing."""

    where: dict[int, tuple[int, int]] = field(default_factory=dict)  # toss index -> (offset, length) of its line
    end: int = 0  # byte offset after the last whole line
    caught: int = 0
    sim_seconds: float = 0.0


def _earlier_lines(path: Path, seeds: Sequence[int], policy: str) -> EarlierLines:
    """The whole lines of an earlier run of ``seeds`` and ``policy`` in ``path`` (none if
    there is no file). A last line without its newline (the run stopped while writing it)
    is left out, to be run again; a line of another run (another toss seed at its index,
    an index beyond ``seeds``, another policy) or one that is not a result line is a
    ``ResumeError``."""
    kept = EarlierLines()
    if not path.exists():
        return kept
    with path.open("rb") as fh:
        for number, raw in enumerate(fh, 1):
            if not raw.endswith(b"\n"):
                break
            at = f"{path} line {number}"
            try:
                res = json.loads(raw)
                i, seed, pol = res["index"], res["toss_seed"], res.get("policy")
                sim_seconds = res.get("sim_seconds") or 0.0
                # the fields the run and its summary count on, as a worker writes them
                if not (type(i) is int and type(seed) is int and isinstance(res.get("caught"), bool)
                        and type(sim_seconds) in (int, float) and math.isfinite(sim_seconds)):
                    raise TypeError
            except (ValueError, KeyError, TypeError):
                raise ResumeError(f"{at} is not a result line of a campaign") from None
            if not 0 <= i < len(seeds):
                raise ResumeError(f"{at} is toss {i}, beyond the {len(seeds)} tosses asked for")
            if seed != seeds[i] or pol != policy:
                raise ResumeError(f"{at} is toss {i} of another run (toss seed {seed}, policy {pol!r}; "
                                  f"this run's: {seeds[i]}, {policy!r})")
            if i not in kept.where:
                kept.where[i] = (kept.end, len(raw))
                kept.caught += res["caught"]
                kept.sim_seconds += float(sim_seconds)
            kept.end += len(raw)
    return kept


class ResultLines(_LazySequence):
    """The result lines of a run in index order, each read from its ``results.jsonl``
    when asked for: a run of millions of tosses holds one byte offset a toss, not its
    lines. ``offsets`` are the n + 1 byte offsets of the lines' starts and the file's end."""

    def __init__(self, path: Path, offsets: np.ndarray, resumed: int = 0, resumed_sim_seconds: float = 0.0):
        self.path, self.offsets = Path(path), np.asarray(offsets, dtype=np.int64)
        # how many of the lines an earlier run left (``run_tosses(resume=True)``), and their simulated time
        self.resumed, self.resumed_sim_seconds = int(resumed), float(resumed_sim_seconds)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def _item(self, i: int) -> dict:
        with self.path.open("rb") as fh:
            fh.seek(self.offsets[i])
            return json.loads(fh.read(self.offsets[i + 1] - self.offsets[i]))

    def __iter__(self):
        with self.path.open("rb") as fh:
            for _ in range(len(self)):
                yield json.loads(fh.readline())

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and len(other) == len(self) and all(a == b for a, b in zip(self, other))

    def __repr__(self) -> str:
        return f"ResultLines({str(self.path)!r}, {len(self)} lines)"


def _run_and_write(seeds, policy, workers, results_path: Path, fn, progress, desc, ray,
                   earlier: EarlierLines | None = None) -> ResultLines:
    from tqdm import tqdm

    earlier = earlier or EarlierLines()
    where = dict(earlier.where)  # index -> (offset, length) of its line in arrival order
    caught = earlier.caught
    todo = ((i, s) for i, s in enumerate(seeds) if i not in earlier.where)
    left = len(seeds) - len(earlier.where)
    bar = tqdm(total=len(seeds), initial=len(where), desc=desc or policy, unit="toss", file=sys.stderr,
               disable=not progress)
    try:
        with results_path.open("r+b" if earlier.end else "wb") as fh:
            fh.truncate(earlier.end)  # a last line cut short goes
            fh.seek(earlier.end)

            def keep(res: dict) -> None:
                nonlocal caught
                line = (json.dumps(res) + "\n").encode()
                where[res["index"]] = (fh.tell(), len(line))
                fh.write(line)
                fh.flush()
                os.fsync(fh.fileno())
                caught += bool(res.get("caught"))
                bar.update(1)
                bar.set_postfix(caught=caught)

            if ray is not None:
                for res in _ray_results(ray, fn, todo, policy, workers):
                    keep(res)
            elif workers == 1 or left <= 1:
                for i, s in todo:
                    keep(_run_one(fn, i, s, policy))
            else:
                ctx = get_context("spawn")
                with ProcessPoolExecutor(max_workers=min(workers, left), mp_context=ctx,
                                         initializer=init_pool_worker, initargs=(os.getpid(),)) as pool:
                    # two a worker in flight: no worker waits for its next toss
                    finished = _as_finished(lambda job: pool.submit(_run_one, fn, *job, policy),
                                            lambda futs: wait(futs, return_when=FIRST_COMPLETED),
                                            Future.result, todo, 2 * workers)
                    try:
                        for res in finished:  # a dead worker (BrokenProcessPool) raises here, lines kept
                            keep(res)
                    except KeyboardInterrupt:  # stopped: the tosses not begun are dropped, not waited for
                        pool.shutdown(wait=True, cancel_futures=True)
                        raise
    finally:
        bar.close()
    # the lines again in index order, copied byte for byte
    offsets = np.zeros(len(seeds) + 1, dtype=np.int64)
    tmp = results_path.with_suffix(".jsonl.tmp")
    with results_path.open("rb") as src, tmp.open("wb") as dst:
        for i in range(len(seeds)):
            start, length = where[i]
            src.seek(start)
            dst.write(src.read(length))
            offsets[i + 1] = offsets[i] + length
    os.replace(tmp, results_path)
    return ResultLines(results_path, offsets, len(earlier.where), earlier.sim_seconds)


# ---------------------------------------------------------------- summary
#: where a missed ball first met the hand (``first_hand_contact`` of a result line)
CONTACTS = ("between the fingers", "outside the fingers", "never touched")


def miss_contact(line: dict) -> str:
    """Where the missed ball of ``line`` first met the hand: between the fingers (in the
    hand's mouth), outside them (a finger's back, the housing, the arm: the thesis's
    "impacted the end effector", 5.2), never, or "unknown" for a line written without it."""
    if "first_hand_contact" not in line:
        return "unknown"
    c = line["first_hand_contact"]
    if c is None:
        return "never touched"
    return "between the fingers" if c["between_fingers"] else "outside the fingers"


def count_misses(results: Iterable[dict], modes: Iterable[str] = (), contacts: Iterable[str] = ()) -> tuple[dict, dict]:
    """The misses among ``results`` counted by failure mode and by where the ball first met
    the hand (``miss_contact``); every one of ``modes`` and ``contacts`` is listed, at 0 if none."""
    by_mode, by_contact = {m: 0 for m in modes}, {c: 0 for c in contacts}
    for r in results:
        if not r["caught"]:
            m, c = r.get("failure_mode") or "unknown", miss_contact(r)
            by_mode[m] = by_mode.get(m, 0) + 1
            by_contact[c] = by_contact.get(c, 0) + 1
    return by_mode, by_contact


def summarise_results(results: list[dict]) -> dict:
    """Success rate with its Wilson 95 % interval, misses by mode and by where the ball
    first met the hand, longest run of catches, the arm's tracking error before the catch."""
    from activecatch.experiments.arm_tracking import tracking_block
    from activecatch.experiments.catch import MISS_MODES

    n = len(results)
    caught = sum(bool(r["caught"]) for r in results)
    modes, contacts = count_misses(results, MISS_MODES, CONTACTS)
    lo, hi = wilson_interval(caught, n)
    return {
        "tosses": n,
        "caught": caught,
        "success_rate": caught / n,
        "ci95": [lo, hi],
        "misses_by_mode": modes,
        "misses_by_contact": contacts,
        "errors": sum(r.get("failure_mode") == ERROR_MODE for r in results),
        "longest_catch_run": longest_run(bool(r["caught"]) for r in results),
        # the arm's Cartesian tracking error in the last 0.2 s before the catch (5.1: within 1 cm)
        "arm_tracking": tracking_block(results),
        "sim_seconds": float(sum(float(r.get("sim_seconds") or 0.0) for r in results)),
    }


def resume_counts(runs) -> dict:
    """What an experiment's ``resume`` kept: ``resumed``, the lines of its runs
    (``ResultLines``, one a setting) that an earlier run had left, of ``result_lines`` in all."""
    runs = list(runs)
    return {"resumed": sum(r.resumed for r in runs), "result_lines": sum(len(r) for r in runs)}


def paired(reference: list[dict], other: list[dict]) -> dict:
    """Toss-by-toss comparison of two runs of the same seeds: how many both caught,
    only one of them, neither; and the exact two-sided McNemar p-value (a binomial
    test of the discordant tosses at 1/2; 1.0 when there are none)."""
    from scipy.stats import binomtest

    if [r["toss_seed"] for r in reference] != [r["toss_seed"] for r in other]:
        raise ValueError("paired runs must hold the same toss seeds in the same order")
    a = np.array([bool(r["caught"]) for r in reference])
    b = np.array([bool(r["caught"]) for r in other])
    only_ref, only_other = int(np.sum(a & ~b)), int(np.sum(~a & b))
    n = only_ref + only_other
    return {"both": int(np.sum(a & b)), "only_reference": only_ref, "only_this": only_other,
            "neither": int(np.sum(~a & ~b)),
            "mcnemar_p": 1.0 if n == 0 else float(binomtest(only_other, n, 0.5).pvalue)}


def rate_bars(ax, summaries: list[dict], labels: list[str], color="tab:blue", offset: float = 0.0,
              width: float = 0.8, label: str | None = None) -> None:
    """Bars of the success rates of ``summaries`` (``summarise_results``) with their
    Wilson 95 % intervals, in %, on the matplotlib axes ``ax``, ticked ``labels``;
    ``offset`` and ``width`` place a group of bars beside another, ``label`` names it."""
    rates = [100 * s["success_rate"] for s in summaries]
    lo = [100 * (s["success_rate"] - s["ci95"][0]) for s in summaries]
    hi = [100 * (s["ci95"][1] - s["success_rate"]) for s in summaries]
    ax.bar(np.arange(len(summaries)) + offset, rates, width, yerr=[lo, hi], capsize=4, color=color, label=label)
    ax.set_xticks(range(len(summaries)), labels, fontsize=7 if len(summaries) > 4 else None)
    ax.set_ylabel("caught (%), 95 % interval")
    ax.set_ylim(0, 105)


def run_campaign(tosses: int, seed: int, policy: str, workers: int, out_dir, progress: bool = True,
                 backend: str = "processes", ray_address: str | None = None, resume: bool = False) -> dict:
    """N seeded tosses of ``policy`` on W processes (or W at a time on Ray: ``run_tosses``);
    writes ``results.jsonl`` and ``summary.json`` in ``out_dir`` and returns the summary (5.2).
    ``resume``: go on from the lines a stopped run of the same campaign (seed and policy;
    any number of tosses up to ``tosses``) left in ``out_dir`` (``run_tosses``)."""
    tosses, seed, workers = int(tosses), int(seed), int(workers)
    check_policy(policy)
    seeds = toss_seeds(seed, tosses)
    if workers <= 0:
        raise ValueError(f"workers must be positive, got {workers}")
    out = Path(out_dir)
    with backend_session(backend, workers, ray_address):  # joined before anything is written
        out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()  # speed report only
        results = run_tosses(seeds, policy, workers, out / "results.jsonl", progress=progress, backend=backend,
                             ray_address=ray_address, resume=resume)
        wall = time.perf_counter() - t0
    summary = summarise_results(results)
    ran_now = summary["sim_seconds"] - results.resumed_sim_seconds  # the speed of this run's own tosses
    summary.update(
        resumed=results.resumed,
        # the same lines counted as the thesis counted its 53 of 75 (5.2)
        repeatability=repeatability(results),
        # the rate against release speed and catch distance (5.2: "faster or farther from the base")
        difficulty=difficulty(results),
        wall_seconds=wall,
        sim_per_wall=ran_now / wall if wall > 0 and results.resumed < len(results) else None,
        policy=policy,
        seed=seed,
        workers=workers,
        backend=backend,
        toss_seeds=TOSS_SEED_RULE,
        results="results.jsonl",
        figure="difficulty.png",
    )
    difficulty_figure(summary["difficulty"], out / "difficulty.png",
                      f"{policy} policy, {tosses} tosses of campaign seed {seed}")
    write_summary(out, summary)
    return summary
