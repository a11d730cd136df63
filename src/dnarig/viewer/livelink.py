"""Live Link Face over UDP for the face board (``dnarig view --livelink-port 11111``).

:class:`LiveLink` listens for the iPhone app's UDP packets (the protocol of
:mod:`dnarig.exchange.takes.livelinkface`), maps each through the same table and calibration as
``dnarig take`` (the neutral and range come from the first ``warmup`` packets; before that the
curves pass uncalibrated) and publishes the GUI values: the newest packet wins, a page that is
busy skips to the latest. Malformed packets are counted and dropped; nothing a sender does
stops the server.

Routes it adds to the viewer app: ``GET /api/livelink`` (``enabled``, counters and the latest
controls; ``{"enabled": false}`` without ``--livelink-port``) and ``WS /ws/live``
(``{"type": "live", "seq", "controls"}`` text messages, latest only).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import Any, Optional

import numpy as np
from starlette.requests import Request
from starlette.responses import JSONResponse
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from dnarig.anim.calibration import Calibration, calibrate
from dnarig.anim.mapping import gui_ranges, plan_mapping
from dnarig.exchange.takes.livelinkface import PACKET_NAMES, decode_packet
from dnarig.anim.take import Take

__all__ = ["LiveLink", "DEFAULT_PORT"]

DEFAULT_PORT = 11111


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, live: "LiveLink") -> None:
        self.live = live

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.live.feed(data)

    def error_received(self, exc: Exception) -> None:  # ICMP errors and the like: not fatal
        self.live.errors += 1


class LiveLink:
    """Live Link Face packets -> GUI values of ``rig``'s controls (see the module docstring)."""

    def __init__(self, rig: Any, port: int = DEFAULT_PORT, host: str = "0.0.0.0", mapping: Any = None,
                 warmup: int = 60) -> None:
        names, low, high = gui_ranges(rig)
        self.plan = plan_mapping(PACKET_NAMES, names, mapping)
        index = [names.index(c) for c in self.plan.controls]
        self.low, self.high = low[index], high[index]
        self._source = [PACKET_NAMES.index(s) for s in self.plan.sources]
        self.host, self.port, self.warmup = host, int(port), int(warmup)
        self.packets = self.dropped = self.errors = self.seq = 0
        self.controls: dict = {}
        self.calibration: Optional[Calibration] = None
        self._history: list = []
        self._subscribers: set = set()
        self._transport: Optional[asyncio.DatagramTransport] = None

    # ------------------------------------------------------------------ packets

    def feed(self, data: bytes) -> bool:
        """Map one packet; ``False`` (and ``dropped`` counted) when it is malformed or short."""
        try:
            packet = decode_packet(bytes(data))
        except ValueError:
            self.dropped += 1
            return False
        if len(packet.values) < len(PACKET_NAMES):
            self.dropped += 1
            return False
        source = packet.values[self._source]
        self.packets += 1
        if self.calibration is None and self.warmup > 0:
            self._history.append(source)
            if len(self._history) >= self.warmup:
                history = np.asarray(self._history)
                take = Take(self.plan.sources, history, np.arange(len(history)) / packet.rate,
                            np.ones(len(history), bool), packet.rate, "llv")
                self.calibration = calibrate(take, "auto", self.plan.bipolar)
                self._history = []
        if self.calibration is not None:
            source = self.calibration.apply(source[None])[0]
        values = np.clip(source @ self.plan.matrix, self.low, self.high)
        self.controls = {n: float(v) for n, v in zip(self.plan.controls, values)}
        self.seq += 1
        for queue in self._subscribers:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(self.seq)
        return True

    # ------------------------------------------------------------------ server

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(lambda: _Protocol(self),
                                                                 local_addr=(self.host, self.port))
        self.port = self._transport.get_extra_info("sockname")[1]

    def stop(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    @contextlib.asynccontextmanager
    async def lifespan(self, app: Any):
        await self.start()
        try:
            yield
        finally:
            self.stop()

    def state(self) -> dict:
        return {"enabled": True, "port": self.port, "packets": self.packets, "dropped": self.dropped, "seq": self.seq,
                "calibrated": self.calibration is not None, "controls": self.controls}

    async def _status(self, request: Request) -> JSONResponse:
        return JSONResponse(self.state())

    async def _websocket(self, ws: WebSocket) -> None:
        await ws.accept()
        queue: asyncio.Queue = asyncio.Queue(maxsize=1)
        self._subscribers.add(queue)
        try:
            while True:
                seq = await queue.get()
                await ws.send_text(json.dumps({"type": "live", "seq": seq, "controls": self.controls}))
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            self._subscribers.discard(queue)

    def routes(self) -> list:
        return [Route("/api/livelink", self._status), WebSocketRoute("/ws/live", self._websocket)]

    @staticmethod
    def disabled_routes() -> list:
        """What a viewer without Live Link serves: ``GET /api/livelink`` -> ``{"enabled": false}``."""
        async def status(request: Request) -> JSONResponse:
            return JSONResponse({"enabled": False})
        return [Route("/api/livelink", status)]
