"""Benchmark of ``powerball serve``: HTTP over loopback against the in-process call, same run.

Starts the real command (``python -m powerball_pin serve --port 0``) in its own process and
measures, against the same computation called in this process (the baseline):

* latency p50 / p99 of one FK and one IK request (a keep-alive ``http.client`` connection,
  sequential requests), min over ``--repeats`` rounds;
* requests per second of FK with 8 client processes (keep-alive, concurrent);
* batch IK throughput: ``--batch`` poses in one ``POST /v1/ik/batch`` against
  ``IKSolver.solve_batch`` in process;
* with ``--load``: 8 clients x ``--load-requests`` / 8 FK requests, every answer checked against
  the in-process FK (none may be lost or wrong), and the server's RSS (``/proc/PID/status``
  VmRSS) after each tenth of them.

Prints the machine (CPU model, SIMD level from ``lscpu`` flags, cores) and the load average
before and after: the figures are only comparable within one run.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import platform
import subprocess
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from powerball_pin.ik import IKSolver, use_compiled_kernel  # noqa: E402
from powerball_pin.model.kinematics import Kinematics  # noqa: E402
from powerball_pin.model.model_file import default_model  # noqa: E402

HEADERS = {"Content-Type": "application/json"}


def machine() -> str:
    flags, model = "", platform.processor()
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in text.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
            if line.startswith("Flags:"):
                flags = line
    except OSError:
        pass
    simd = next((level for level in ("avx512f", "avx2", "avx", "sse4_2") if f" {level}" in flags),
                "unknown")
    return f"{model}, SIMD up to {simd}, {os.cpu_count()} cores, Python {platform.python_version()}"


def start_server() -> tuple[subprocess.Popen, str, int]:
    process = subprocess.Popen([sys.executable, "-m", "powerball_pin", "serve", "--port", "0",
                                "--max-batch", "100000", "--max-body-bytes", "67108864",
                                "--request-seconds", "120"], cwd=ROOT,
                               stdout=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONPATH": str(ROOT)})
    line = process.stdout.readline()
    url = line.split("listening on ")[1].split("/ ")[0]
    host, port = url.removeprefix("http://").split(":")
    return process, host, int(port)


def post(connection: http.client.HTTPConnection, path: str, body: dict) -> dict:
    connection.request("POST", path, json.dumps(body), HEADERS)
    response = connection.getresponse()
    data = response.read()
    if response.status != 200:
        raise RuntimeError(f"{path}: {response.status} {data[:200]!r}")
    return json.loads(data)


def latencies(function, bodies) -> np.ndarray:
    times = np.empty(len(bodies))
    for k, body in enumerate(bodies):
        start = time.perf_counter()
        function(body)
        times[k] = time.perf_counter() - start
    return times


def percentiles(rounds: list[np.ndarray]) -> tuple[float, float]:
    """min over rounds of p50 and of p99, microseconds."""
    return (min(float(np.percentile(r, 50)) for r in rounds) * 1e6,
            min(float(np.percentile(r, 99)) for r in rounds) * 1e6)


def client_fk(args: tuple[str, int, list[list[float]], bool]) -> tuple[int, int, float]:
    host, port, qs, check = args
    kinematics = Kinematics(default_model()) if check else None
    connection = http.client.HTTPConnection(host, port, timeout=120)
    good = lost = 0
    start = time.perf_counter()
    for q in qs:
        try:
            answer = post(connection, "/v1/fk", {"q_rad": q})
        except (OSError, RuntimeError, http.client.HTTPException):
            lost += 1
            connection = http.client.HTTPConnection(host, port, timeout=120)
            continue
        if kinematics is None or answer["matrix_m"] == kinematics.transform_frame_to_world(
                np.array(q)).tolist():
            good += 1
        else:
            lost += 1
    return good, lost, time.perf_counter() - start


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=500, help="sequential requests per round")
    parser.add_argument("--repeats", type=int, default=5, help="rounds (the min is quoted)")
    parser.add_argument("--batch", type=int, default=10_000, help="poses of the batch IK figure")
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--load", action="store_true", help="run the bounded load test")
    parser.add_argument("--load-requests", type=int, default=20_000)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    print(f"load average at start: {os.getloadavg()[0]:.2f} (the machine is shared)")
    model = default_model()
    kinematics, solver = Kinematics(model), IKSolver(model)
    use_compiled_kernel(True)  # as the service does (it warms up the compiled kernels)
    rng = np.random.default_rng(0)
    qs = model.random_configurations(args.requests, rng)
    targets = kinematics.transforms_frame_to_world(qs)
    solver.solve(targets[0])
    solver.solve_batch(targets[:2])
    process, host, port = start_server()
    try:
        connection = http.client.HTTPConnection(host, port, timeout=120)
        fk_bodies = [{"q_rad": q.tolist()} for q in qs]
        ik_bodies = [{"pose": {"matrix_m": t.tolist()}, "previous_q_rad": q.tolist()}
                     for q, t in zip(qs, targets, strict=True)]
        for body in fk_bodies[:50] + ik_bodies[:50]:  # warm the connection and the page cache
            post(connection, "/v1/ik" if "pose" in body else "/v1/fk", body)
        rows = []
        for name, path, bodies, local in (
                ("FK", "/v1/fk", fk_bodies,
                 lambda b: kinematics.transform_frame_to_world(np.array(b["q_rad"]))),
                ("IK", "/v1/ik", ik_bodies,
                 lambda b: solver.solve(np.array(b["pose"]["matrix_m"]),
                                        previous=np.array(b["previous_q_rad"])).solutions)):
            remote = [latencies(lambda b, p=path: post(connection, p, b), bodies)
                      for _ in range(args.repeats)]
            inproc = [latencies(local, bodies) for _ in range(args.repeats)]
            rows.append((name, *percentiles(remote), *percentiles(inproc)))
        print(f"{'request':8} {'HTTP p50 us':>12} {'p99 us':>9} {'in-process p50 us':>18} "
              f"{'p99 us':>9} {'ratio p50':>10}")
        for name, p50, p99, l50, l99 in rows:
            print(f"{name:8} {p50:12.1f} {p99:9.1f} {l50:18.2f} {l99:9.2f} {p50 / l50:10.0f}")

        per_client = [qs[k::args.clients].tolist() for k in range(args.clients)]
        with Pool(args.clients) as pool:
            best = 0.0
            for _ in range(args.repeats):
                start = time.perf_counter()
                results = pool.map(client_fk, [(host, port, chunk, False) for chunk in per_client])
                elapsed = time.perf_counter() - start
                assert sum(r[1] for r in results) == 0
                best = max(best, sum(r[0] for r in results) / elapsed)
        print(f"FK requests per second, {args.clients} keep-alive clients: {best:.0f} "
              f"(best of {args.repeats})")

        poses = kinematics.transforms_frame_to_world(model.random_configurations(args.batch, rng))
        body = {"poses": {"matrix_m": poses.tolist()}}
        encoded = json.dumps(body)
        remote_times, local_times = [], []
        connection = http.client.HTTPConnection(host, port, timeout=120)  # the old one idled out
        for _ in range(args.repeats):
            start = time.perf_counter()
            connection.request("POST", "/v1/ik/batch", encoded, HEADERS)
            response = connection.getresponse()
            answer = json.loads(response.read())
            remote_times.append(time.perf_counter() - start)
            assert response.status == 200 and len(answer["valid"]) == args.batch
            start = time.perf_counter()
            solver.solve_batch(poses)
            local_times.append(time.perf_counter() - start)
        remote_rate, local_rate = args.batch / min(remote_times), args.batch / min(local_times)
        print(f"batch IK of {args.batch} poses: HTTP {remote_rate:,.0f} poses/s "
              f"({min(remote_times) * 1e3:.0f} ms, body {len(encoded) / 1e6:.1f} MB), in process "
              f"{local_rate:,.0f} poses/s ({min(local_times) * 1e3:.0f} ms), ratio "
              f"{local_rate / remote_rate:.1f}")

        if args.load:
            load_qs = model.random_configurations(args.load_requests, rng).tolist()
            tenth = max(args.load_requests // 10, args.clients)
            rss = [rss_kib(process.pid)]
            good = lost = 0
            start = time.perf_counter()
            with Pool(args.clients) as pool:
                for begin in range(0, len(load_qs), tenth):
                    block = load_qs[begin:begin + tenth]
                    chunks = [(host, port, block[k::args.clients], True)
                              for k in range(args.clients)]
                    for g, lo, _ in pool.map(client_fk, chunks):
                        good, lost = good + g, lost + lo
                    rss.append(rss_kib(process.pid))
            elapsed = time.perf_counter() - start
            print(f"load: {args.clients} clients, {len(load_qs)} FK requests in {elapsed:.1f} s: "
                  f"{good} right, {lost} lost or wrong; server RSS MiB at each tenth: "
                  + " ".join(f"{r / 1024:.1f}" for r in rss))
    finally:
        process.terminate()
        out, _ = process.communicate(timeout=60)
    print(f"server: {out.strip().splitlines()[-1]} (exit {process.returncode})")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
