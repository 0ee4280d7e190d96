"""The HMI's FastAPI app: pages, REST, WebSockets, health and metrics. Wiring only.

`create_app(settings, session=None)`: with no session the app opens its own Zenoh session
from `settings.zenoh` at start-up and closes it at shutdown; with one (e.g. `tla demo` sharing
its session) it uses it and leaves it open. The Zenoh feed (`hmi.feed`) starts and stops with
the app's lifespan, on whatever asyncio loop serves the app (see `hmi.server`).

Routes:
    /                       operator view (static/operator.html)
    /vehicle/{id}           driver view (static/driver.html)
    /api/site               the operator snapshot (`SiteView`), as pushed on /ws/site
    /api/map                roads, signals (with phase timelines) and friction (`MapView`)
    /api/vehicles           every vehicle (`VehicleView`), /api/vehicles/{id}: one, 404 unknown
    /healthz                liveness and a few counts
    /metrics                Prometheus text format (`hmi.metrics`)
    /openapi.json, /docs    the OpenAPI document and an offline page listing it
    /ws/site, /ws/vehicle/{id}   JSON snapshots pushed at up to `push_hz` (`hmi.push`)
    /static/...             ES modules, CSS
"""

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import zenoh
from fastapi import FastAPI, HTTPException, Response, WebSocket
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from hmi.feed import HmiFeed
from hmi.hub import Hub
from hmi.metrics import registry_for
from hmi.push import serve_socket
from hmi.settings import HmiSettings
from hmi.views import Health, MapView, SiteView, VehicleView
from services.common.zenoh_setup import build_config
from services.contract.ids import InvalidIdError, check_id

STATIC = Path(__file__).parent / "static"


def _version() -> str:
    try:
        return version("tla-edge")
    except PackageNotFoundError:
        return "0"


def _vehicle_id(value: str) -> str:
    try:
        return check_id(value, "vehicle id")
    except InvalidIdError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from exc


def create_app(settings: HmiSettings, session: zenoh.Session | None = None) -> FastAPI:
    """The HMI app for `settings`; `session`: a Zenoh session to share (else its own)."""
    hub = Hub(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        own = session is None
        sess = (
            await asyncio.to_thread(zenoh.open, build_config(settings.zenoh))
            if session is None
            else session
        )
        feed = HmiFeed(sess, hub, asyncio.get_running_loop())
        feed.start()
        hub.session = sess
        try:
            yield
        finally:
            hub.session = None
            await asyncio.to_thread(feed.close)
            if own:
                await asyncio.to_thread(sess.close)

    app = FastAPI(
        title="tla-edge HMI",
        version=_version(),
        summary="Driver and operator views of a tla-edge site's key space.",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.state.hub = hub
    registry = registry_for(hub)

    @app.get("/", include_in_schema=False)
    async def operator_page() -> FileResponse:
        return FileResponse(STATIC / "operator.html")

    @app.get("/vehicle/{vehicle_id}", include_in_schema=False)
    async def driver_page(vehicle_id: str) -> FileResponse:
        _vehicle_id(vehicle_id)
        return FileResponse(STATIC / "driver.html")

    @app.get("/docs", include_in_schema=False)
    async def docs_page() -> FileResponse:
        return FileResponse(STATIC / "docs.html")

    @app.get("/api/site", tags=["state"])
    async def get_site() -> SiteView:
        """Everything the operator view shows: map, vehicles, health, site time."""
        return hub.site_view()

    @app.get("/api/map", tags=["state"])
    async def get_map() -> MapView:
        """Roads, signals (with past and future phases) and friction profiles."""
        return hub.state.map_view(hub.clock())

    @app.get("/api/vehicles", tags=["state"])
    async def get_vehicles() -> list[VehicleView]:
        """Every vehicle tracked, by id."""
        return hub.state.vehicle_views(hub.clock())

    @app.get(
        "/api/vehicles/{vehicle_id}",
        tags=["state"],
        responses={404: {"description": "No such vehicle (never seen, or forgotten)"}},
    )
    async def get_vehicle(vehicle_id: str) -> VehicleView:
        """One vehicle: last samples and advice, position, lights ahead, trajectory."""
        view = hub.state.vehicle_view(_vehicle_id(vehicle_id), hub.clock())
        if view is None:
            raise HTTPException(status_code=404, detail=f"unknown vehicle {vehicle_id!r}")
        return view

    @app.get("/healthz", tags=["ops"])
    async def healthz() -> Health:
        """Liveness: the app answers; counts of what it holds."""
        return Health(
            status="ok",
            site=settings.site,
            instance=settings.instance,
            zenoh=hub.feed_running,
            zenoh_links=hub.zenoh_links(),
            vehicles=len(hub.state.vehicle_ids),
            signals=hub.state.signal_count,
            roads=len(hub.state.roads),
            websocket_clients=sum(hub.clients.values()),
        )

    @app.get("/metrics", tags=["ops"], response_class=Response)
    async def metrics() -> Response:
        """Prometheus metrics (text exposition format)."""
        return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)

    @app.websocket("/ws/site")
    async def ws_site(ws: WebSocket) -> None:
        hub.clients["site"] += 1
        try:
            await serve_socket(
                ws,
                hub.site_json,
                hub.changes,
                push_hz=settings.push_hz,
                heartbeat_s=settings.heartbeat_s,
            )
        finally:
            hub.clients["site"] -= 1

    @app.websocket("/ws/vehicle/{vehicle_id}")
    async def ws_vehicle(ws: WebSocket, vehicle_id: str) -> None:
        try:
            vid = check_id(vehicle_id, "vehicle id")
        except InvalidIdError as exc:
            await ws.close(code=1008, reason=str(exc)[:120])
            return
        hub.clients["vehicle"] += 1
        try:
            await serve_socket(
                ws,
                lambda: hub.vehicle_page(vid).model_dump_json(),
                hub.changes,
                push_hz=settings.push_hz,
                heartbeat_s=settings.heartbeat_s,
            )
        finally:
            hub.clients["vehicle"] -= 1

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app
