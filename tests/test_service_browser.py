"""The page of ``powerball serve`` in headless Chromium: move the target, the drawn arms follow.

The real service runs on a free loopback port; Chromium (software WebGL) opens ``/`` and is
driven over the DevTools protocol (tornado's websocket client): a scripted ``change`` of the x
field, then a Shift + mouse drag in the scene, each move the target. After each, the solutions
the page draws (their codes and joint angles, read from the page) are those the Python API gives
for the pose in the fields, and the link matrices in Meshcat's scene tree changed to the ones the
service's ``/v1/view/arm_poses`` gives for them. The last screenshot is docs/images/service_page.png
(``POWERBALL_UPDATE_SCREENSHOTS=1`` copies it there).
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
from browser import pixels_of_hue, require_chromium
from service_client import call, running_service

from powerball_pin.ik import solve_ik
from powerball_pin.model.model_file import default_model
from powerball_pin.model.transforms import transform_from_xyz_quaternion
from powerball_pin.visualization.ik_view import SOLUTION_COLORS

ROOT = Path(__file__).resolve().parent.parent
SCREENSHOT = ROOT / "docs" / "images" / "service_page.png"


class DevTools:
    """A minimal Chrome DevTools protocol client: ``await send(method, **params)``."""

    def __init__(self, connection) -> None:
        self.connection, self.next_id = connection, 0

    async def send(self, method: str, **params):
        self.next_id += 1
        await self.connection.write_message(json.dumps({"id": self.next_id, "method": method,
                                                        "params": params}))
        while True:
            message = json.loads(await asyncio.wait_for(self.connection.read_message(), 120))
            if message.get("id") == self.next_id:
                assert "error" not in message, message
                return message["result"]

    async def evaluate(self, expression: str):
        result = await self.send("Runtime.evaluate", expression=expression, returnByValue=True,
                                 awaitPromise=True)
        assert "exceptionDetails" not in result, result
        return result["result"].get("value")

    async def wait_for_solves(self, count: int) -> dict:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            state = await self.evaluate(
                "window.powerballPage ? JSON.stringify({solves: powerballPage.state.solves, "
                "drawn: powerballPage.state.drawn, error: powerballPage.state.error, "
                "busy: powerballPage.state.busy}) : null")
            if state is not None:
                state = json.loads(state)
                if state["solves"] >= count and not state["busy"]:
                    return state
            await asyncio.sleep(0.2)
        raise AssertionError(f"the page did not solve {count} times: {state}")


def _start_chromium(browser: str, profile: str) -> tuple[subprocess.Popen, str]:
    process = subprocess.Popen(
        [browser, "--headless=new", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--no-sandbox", "--disable-gpu-sandbox", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", f"--user-data-dir={profile}", "--remote-debugging-port=0",
         "--remote-debugging-address=127.0.0.1", "--window-size=1280,800", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        match = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
        if match:
            return process, match.group(1)
        if not line and process.poll() is not None:
            break
    process.kill()
    raise AssertionError("Chromium did not start its DevTools endpoint")


def _page_socket(port: str) -> str:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30) as response:
        targets = json.load(response)
    return next(t["webSocketDebuggerUrl"] for t in targets if t["type"] == "page")


async def _drive(socket_url: str, page_url: str, shots: Path) -> list[dict]:
    from tornado.websocket import websocket_connect

    connection = await websocket_connect(socket_url, max_message_size=64 * 1024 * 1024)
    tools = DevTools(connection)
    await tools.send("Page.enable")
    await tools.send("Emulation.setDeviceMetricsOverride", width=1280, height=800,
                     deviceScaleFactor=1, mobile=False)
    await tools.send("Page.navigate", url=page_url)
    states = []
    node = None
    for step in ("load", "field", "drag"):
        if step == "field":
            await tools.evaluate("(function () { var f = document.getElementById('px');"
                                 "f.value = (parseFloat(f.value) + 0.06).toFixed(4);"
                                 "f.dispatchEvent(new Event('change')); })()")
        elif step == "drag":
            for kind, x, y, buttons in (("mousePressed", 900, 420, 1), ("mouseMoved", 906, 417, 1),
                                        ("mouseMoved", 912, 414, 1),
                                        ("mouseReleased", 912, 414, 0)):
                await tools.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
                                 buttons=buttons, clickCount=1, modifiers=8)  # 8: Shift
        state = await tools.wait_for_solves(len(states) + 1)
        pose = await tools.evaluate("JSON.stringify(['px','py','pz','qw','qx','qy','qz'].map("
                                    "function (i) { return parseFloat("
                                    "document.getElementById(i).value); }))")
        state["fields"] = json.loads(pose)
        code = state["drawn"][0]["topology"] if state["drawn"] else None
        if node is None:
            node = await tools.evaluate("powerballPage.config.nodes[powerballPage.config.nodes"
                                        ".length - 1]")
        state["node"] = node
        state["matrix"] = None if code is None else await tools.evaluate(
            f"powerballPage.nodeMatrix(powerballPage.config.root + '/solution_{code}/{node}')")
        states.append(state)
    shot = await tools.send("Page.captureScreenshot", format="png")
    (shots / "page.png").write_bytes(base64.b64decode(shot["data"]))
    connection.close()
    return states


def test_moving_the_target_redraws_the_solutions_from_the_service(tmp_path):
    from PIL import Image

    browser = require_chromium()
    model = default_model()
    with running_service(None) as running, tempfile.TemporaryDirectory() as profile:
        process, port = _start_chromium(browser, profile)
        try:
            states = asyncio.run(_drive(_page_socket(port), running.url + "/", tmp_path))
        finally:
            process.kill()
            process.wait(30)
        for state in states:
            assert state["error"] is None and state["drawn"], state
            fields = np.array(state["fields"])
            target = transform_from_xyz_quaternion(fields[:3], fields[3:] /
                                                   np.linalg.norm(fields[3:]))
            expected = solve_ik(model, target, respect_limits=False)
            drawn = {s["topology"]: s["q_rad"] for s in state["drawn"]}
            assert set(drawn) == {s.topology for s in expected.all_solutions}
            for solution in expected.all_solutions:  # fields rounded to 1e-4 m: same pose here
                assert np.allclose(drawn[solution.topology], solution.q, atol=1e-9)
            code, q = state["drawn"][0]["topology"], state["drawn"][0]["q_rad"]
            _status, arms = call(running.url, "/v1/view/arm_poses", {"q_rad": [q]})
            served = arms["matrices_column_major_m"][0][arms["nodes"].index(state["node"])]
            # the scene holds float32 matrices, decomposed by three.js into position, quaternion
            # and scale and composed again for drawing: equal to a few 1e-6
            assert np.allclose(state["matrix"], served, atol=1e-5), code
        load, field, drag = states
        assert abs(field["fields"][0] - load["fields"][0] - 0.06) < 1e-9  # the x field moved it
        assert np.linalg.norm(np.subtract(drag["fields"][:3], field["fields"][:3])) > 0.01
        assert drag["fields"][3:] == field["fields"][3:]  # a drag moves, never turns
        for before, after in ((load, field), (field, drag)):
            assert not np.allclose(before["matrix"], after["matrix"], atol=1e-4)
        with Image.open(tmp_path / "page.png") as image:
            pixels = np.asarray(image.convert("RGB"))
        assert pixels.shape[:2] == (800, 1280)
        drawn_colours = [SOLUTION_COLORS[s["topology"]] for s in drag["drawn"]]
        assert sum(pixels_of_hue(pixels, c) > 200 for c in drawn_colours) >= 2
        if os.environ.get("POWERBALL_UPDATE_SCREENSHOTS"):
            shutil.copyfile(tmp_path / "page.png", SCREENSHOT)
