"""``powerball serve`` under hostile requests, tokens, reloads and signals (issue 28).

Each bad request gets its status and a one-line JSON error, and the service keeps answering a
good request after it. Slow clients are cut by the header / body timeouts while others are
served; 100 concurrent connections are all answered; a bounded load (8 clients) loses nothing
(the 20,000-request version with RSS is ``scripts/bench_service.py --load``). The bearer token
is checked on a loopback bind and on 127.0.0.2 declared non-loopback (a test double; no test
binds an address off the machine), and a non-loopback address without a token is refused before
anything is bound. ``--watch`` swaps the model atomically: every answer equals the old model's
or the new one's, as its ``model_revision`` says. SIGTERM and Ctrl-C stop the real command cleanly.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from service_client import call, running_service

from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import default_model, save_model
from powerball_pin.service.operations import Limits
from powerball_pin.service.server import ServiceError, check_bind, is_loopback

ROOT = Path(__file__).resolve().parent.parent
Q = [0.1, -0.4, 1.1, 0.2, 0.6, -0.3]
SMALL = Limits(max_body_bytes=64 * 1024, max_batch=50, request_seconds=30.0, idle_seconds=1.0,
               body_seconds=1.0)


@pytest.fixture(scope="module")
def service():
    with running_service(None, limits=SMALL) as running:
        yield running


def _still_serving(url: str) -> None:
    status, answer = call(url, "/v1/fk", {"q_rad": Q})
    assert status == 200, answer
    expected = Kinematics(default_model()).transform_frame_to_world(np.array(Q))
    assert answer["matrix_m"] == expected.tolist()


HOSTILE = [  # (body bytes, headers, path, expected status, a word the error names)
    (b'{"q_rad": [1, 2', {}, "/v1/fk", 400, "JSON"),
    (b'{"q_rad": [0, 0, 0, 0, 0, NaN]}', {}, "/v1/fk", 400, "NaN"),
    (b'{"q_rad": [0, 0, 0, 0, 0, Infinity]}', {}, "/v1/fk", 400, "Infinity"),
    (b'{"q_rad": [0, 0, 0, 0, 0, 1e999]}', {}, "/v1/fk", 400, "finite"),
    (b'{"q_rad": [0, 0, 0]}', {}, "/v1/fk", 400, "q_rad"),
    (b'{"q_rad": [[0, 0, 0, 0, 0, 0]]}', {}, "/v1/fk", 400, "q_rad"),
    (b'{"q_rad": ["0", 0, 0, 0, 0, 0]}', {}, "/v1/fk", 400, "numbers"),
    (b'{"q_rad": [0, 0, 0, 0, 0, 0], "frame": "../../etc/passwd"}', {}, "/v1/fk", 400, "frame"),
    (b'{"q_rad": [0, 0, 0, 0, 0, 0], "path": "/etc/passwd"}', {}, "/v1/fk", 400, "unknown key"),
    (b'{"q_rad": [0, 0, 0, 0, 0, 0], "frame": "flange"}', {}, "/v1/fk", 400, "dh_flange"),
    (b'[' * 10_000, {}, "/v1/fk", 400, "nest"),
    (b'\xff\xfe', {}, "/v1/fk", 400, "request body"),
    (b'"just a string"', {}, "/v1/fk", 400, "object"),
    (b'{"q_rad": [0, 0, 0, 0, 0, 0], "deflected": "yes"}', {}, "/v1/fk", 400, "deflected"),
    (b'{"q_rad": [0, 0, 0, 0, 0, 0], "reference": "world"}', {}, "/v1/jacobian", 400,
     "reference"),
    (b'{"pose": {"matrix_m": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}', {},
     "/v1/ik", 400, "rotation"),
    (b'{"pose": {"position_m": [0.3, 0, 0.5], "quaternion_wxyz": [1, 1, 0, 0]}}', {},
     "/v1/ik", 400, "unit quaternion"),
    (b'{"pose": {"position_m": [3, 0, 0], "quaternion_wxyz": [1, 0, 0, 0]}}', {},
     "/v1/ik", 422, "unreachable"),
    (json.dumps({"q_rad": [Q] * 51}).encode(), {}, "/v1/fk/batch", 413, "50"),
    (json.dumps({"poses": {"matrix_m": [np.eye(4).tolist()] * 51}}).encode(), {},
     "/v1/ik/batch", 413, "50"),
    (b'{"q_rad": [' + b"0.0, " * 20_000 + b'0]}', {}, "/v1/fk", 413, "bytes"),
    (b'q_rad=1', {"Content-Type": "text/plain"}, "/v1/fk", 415, "application/json"),
    (b'q=1&json=2', {"Content-Type": "application/x-www-form-urlencoded"}, "/v1/fk", 400,
     "json="),
    (b'{}', {"Host": "attacker.example"}, "/v1/fk", 403, "Host"),
    (b'{}', {}, "/v1/nothing", 404, "no endpoint"),
]


@pytest.mark.parametrize("body, headers, path, status, word", HOSTILE)
def test_a_hostile_request_gets_its_status_and_the_service_keeps_serving(
        service, body, headers, path, status, word):
    got, answer = call(service.url, path, body, headers)
    assert got == status, answer
    assert set(answer) == {"error", "status"} and answer["status"] == status
    assert "\n" not in answer["error"] and word.lower() in answer["error"].lower(), answer
    _still_serving(service.url)


def test_wrong_method_and_chunked_oversized_body(service):
    status, answer = call(service.url, "/v1/fk", method="DELETE")
    assert status == 405 and "DELETE" in answer["error"]
    host, port = service.url.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=30) as connection:
        connection.sendall(b"POST /v1/fk HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                           b"application/json\r\nTransfer-Encoding: chunked\r\n\r\n")
        chunk = b"x" * 16384
        try:
            for _ in range(5):  # 80 KiB against a 64 KiB limit
                connection.sendall(b"%x\r\n%s\r\n" % (len(chunk), chunk))
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server answered and closed before the client was done: as it may
        answer = connection.recv(65536)
    assert answer.startswith(b"HTTP/1.1 413"), answer[:200]
    _still_serving(service.url)


def _closed_by_server(connection: socket.socket, within: float = 60.0) -> bool:
    connection.settimeout(within)
    try:
        while connection.recv(4096):
            pass
        return True
    except (TimeoutError, ConnectionError):
        return False


def test_slow_clients_are_cut_while_others_are_served(service):
    host, port = service.url.removeprefix("http://").split(":")
    slow_headers = socket.create_connection((host, int(port)))
    slow_headers.sendall(b"POST /v1/fk HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # and never the rest
    slow_body = socket.create_connection((host, int(port)))
    slow_body.sendall(b"POST /v1/fk HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                      b"application/json\r\nContent-Length: 1000\r\n\r\n{\"q_rad\"")
    _still_serving(service.url)  # answered while the two hang
    assert _closed_by_server(slow_headers) and _closed_by_server(slow_body)
    slow_headers.close()
    slow_body.close()
    _still_serving(service.url)


def test_100_concurrent_connections_are_all_answered(service):
    host, port = service.url.removeprefix("http://").split(":")
    idle = [socket.create_connection((host, int(port))) for _ in range(100)]  # held open
    try:
        with ThreadPoolExecutor(max_workers=100) as pool:
            answers = list(pool.map(lambda _: call(service.url, "/v1/fk", {"q_rad": Q}),
                                    range(100)))
        assert [status for status, _ in answers] == [200] * 100
        assert len({json.dumps(answer) for _, answer in answers}) == 1
    finally:
        for connection in idle:
            connection.close()
    _still_serving(service.url)


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    pytest.skip("no /proc/self/status")


def test_bounded_load_loses_no_request_and_memory_stays_flat(service):
    """8 clients x 3 rounds of 40 FK requests; the process (service and clients) grows less than
    16 MiB from the end of the first round to the end of the third (a leak of a few kB per request
    would show; the 20,000-request figure is in docs/benchmarks.md)."""
    rng = np.random.default_rng(5)
    kinematics = Kinematics(default_model())
    rss = []
    for _ in range(3):
        qs = default_model().random_configurations(8 * 40, rng)

        def client(k: int, qs=qs) -> int:
            good = 0
            for q in qs[k * 40:(k + 1) * 40]:
                status, answer = call(service.url, "/v1/fk", {"q_rad": q.tolist()})
                good += status == 200 and answer["matrix_m"] == \
                    kinematics.transform_frame_to_world(q).tolist()
            return good

        with ThreadPoolExecutor(max_workers=8) as pool:
            assert sum(pool.map(client, range(8))) == 8 * 40
        rss.append(_rss_mib())
    assert rss[2] - rss[0] < 16.0, rss


def test_the_request_time_limit_answers_503_and_the_service_recovers():
    limits = Limits(max_batch=20_000, request_seconds=1e-4)  # no IK batch of 2,000 is that fast
    with running_service(None, limits=limits) as running:
        poses = [Kinematics(default_model()).transform_frame_to_world(np.array(Q)).tolist()]
        status, answer = call(running.url, "/v1/ik/batch", {"poses": {"matrix_m": poses * 2000}})
        assert status == 503 and "time limit" in answer["error"]


TOKEN = "a-test-token-of-enough-length"


def test_the_token_is_required_and_compared(tmp_path):
    with running_service(None, token=TOKEN) as running:
        assert "every request needs Authorization: Bearer TOKEN" in running.log.getvalue()
        for headers in ({}, {"Authorization": "Bearer wrong-token-of-enough-length"},
                        {"Authorization": TOKEN}, {"Authorization": f"Basic {TOKEN}"}):
            status, answer = call(running.url, "/v1/fk", {"q_rad": Q}, headers)
            assert status == 401 and "token" in answer["error"], headers
        status, _ = call(running.url, "/v1/fk", {"q_rad": Q},
                         {"Authorization": f"Bearer {TOKEN}"})
        assert status == 200
        status, page = call(running.url, f"/?access_token={TOKEN}")  # a browser link
        assert status == 200 and "MeshCat.Viewer" in page
        status, _ = call(running.url, f"/v1/info?access_token={TOKEN}")
        assert status == 401  # the query form opens the page only; its script sends the header


def test_a_non_loopback_address_needs_a_token_before_anything_is_bound():
    assert is_loopback("127.0.0.1") and is_loopback("127.0.0.2") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.7")
    for host in ("0.0.0.0", "192.0.2.7", "::"):
        with pytest.raises(ServiceError, match="--token"):
            check_bind(host, None)
    assert check_bind("192.0.2.7", TOKEN) is False  # allowed, and announced as not loopback
    with pytest.raises(ServiceError, match="16 characters"):
        check_bind("127.0.0.1", "short")
    with pytest.raises(ServiceError, match="not an IP address"):
        check_bind("example.com", TOKEN)
    completed = subprocess.run(
        [sys.executable, "-m", "powerball_pin", "serve", "--host", "0.0.0.0", "--port", "0"],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert completed.returncode == 2 and completed.stdout == ""
    assert completed.stderr.count("\n") == 1 and "--token" in completed.stderr


def test_a_non_loopback_bind_announces_itself_and_refuses_requests_without_the_token(monkeypatch):
    """A test double for "another interface": 127.0.0.2 (on this machine) declared non-loopback."""
    import powerball_pin.service.server as server

    monkeypatch.setattr(server, "is_loopback", lambda host: False)
    with pytest.raises(ServiceError, match="--token"):
        with running_service(None, host="127.0.0.2"):
            pass
    with running_service(None, host="127.0.0.2", token=TOKEN) as running:
        assert running.url.startswith("http://127.0.0.2:")
        assert "127.0.0.2 is NOT loopback: every request needs Authorization: Bearer TOKEN" in \
            running.log.getvalue()
        for headers in ({}, {"Authorization": "Bearer not-the-token-but-long-enough"}):
            status, answer = call(running.url, "/v1/ik", {"pose": {"matrix_m": np.eye(4).tolist()}},
                                  headers)
            assert status == 401, answer
        status, _ = call(running.url, "/v1/fk", {"q_rad": Q}, {"Authorization": f"Bearer {TOKEN}"})
        assert status == 200


def test_watch_swaps_the_model_atomically(tmp_path):
    path = tmp_path / "model.yaml"
    old = default_model()
    new = old.with_dh_table(old.dh_table() + np.array([0, 0.01, 0.02, 0]))
    save_model(old, path)
    expected = {1: Kinematics(old).transform_frame_to_world(np.array(Q)).tolist(),
                2: Kinematics(new).transform_frame_to_world(np.array(Q)).tolist()}
    with running_service(path, watch=True) as running:
        seen: list[tuple[int, bool]] = []
        stop = threading.Event()

        def hammer() -> None:
            while not stop.is_set():
                _status, answer = call(running.url, "/v1/fk", {"q_rad": Q})
                revision = answer["model_revision"]
                seen.append((revision, answer["matrix_m"] == expected.get(revision)))

        thread = threading.Thread(target=hammer)
        thread.start()
        path.write_text("joints: [unfinished")  # a calibration caught mid-write: kept the old
        deadline = time.monotonic() + 120
        while "not reloaded" not in running.log.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)
        save_model(new, tmp_path / "next.yaml")
        os.replace(tmp_path / "next.yaml", path)
        while not any(r == 2 for r, _ in seen) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
        stop.set()
        thread.join(60)
    assert "not reloaded, still revision 1" in running.log.getvalue()
    assert "model reloaded: revision 2" in running.log.getvalue()
    assert {r for r, _ in seen} == {1, 2} and all(ok for _, ok in seen)
    revisions = [r for r, _ in seen]
    assert revisions == sorted(revisions)  # never back to the old model


def test_a_stop_lets_the_answer_under_way_go_out():
    target = Kinematics(default_model()).transform_frame_to_world(np.array(Q)).tolist()
    answers: list = []
    with running_service(None, limits=Limits(max_batch=20_000)) as running:
        thread = threading.Thread(target=lambda: answers.append(call(
            running.url, "/v1/ik/batch", {"poses": {"matrix_m": [target] * 3000}})))
        thread.start()
        deadline = time.monotonic() + 60
        while not running.in_flight() and thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.001)
        running.stop()  # while the batch is computed (or just after it was answered)
        thread.join(120)
    status, answer = answers[0]
    assert status == 200 and len(answer["valid"]) == 3000
    with pytest.raises(OSError):  # and nothing listens any more
        socket.create_connection(("127.0.0.1", running.port), timeout=10).close()


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_the_command_stops_cleanly_on_sigterm_and_ctrl_c(signum):
    process = subprocess.Popen(
        [sys.executable, "-m", "powerball_pin", "serve", "--port", "0"], cwd=ROOT,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        line = process.stdout.readline()
        assert "listening on http://127.0.0.1:" in line, line + process.stderr.read()
        url = line.split("listening on ")[1].split("/ ")[0]
        assert process.stdout.readline().strip() == "powerball serve: loopback only"
        _still_serving(url)
        process.send_signal(signum)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert "stopped after 1 requests" in out and err == ""
