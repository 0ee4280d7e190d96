"""Browser HMI of tla-edge: the driver's warning and the operator's corridor view (issue 7).

A FastAPI app that subscribes one site's key space over Zenoh (`hmi.feed`) into a pure state
core (`hmi.state`) and serves:

- the driver view `/vehicle/{id}` and the operator view `/` (plain ES modules and custom
  elements in `hmi/static/`, no build step), fed by WebSockets `/ws/vehicle/{id}`, `/ws/site`;
- REST `/api/site`, `/api/map`, `/api/vehicles`, `/api/vehicles/{id}`, `/healthz`, `/metrics`
  (Prometheus), `/openapi.json` and an offline `/docs` page.

Run it as `tla hmi [--http HOST:PORT] [--site SITE] [Zenoh flags]`, or inside another program:

    from hmi import HmiSettings, create_app, uvicorn_server, HmiThread

    app = create_app(HmiSettings(site="demo", http="127.0.0.1:8000"), session=zenoh_session)
    # in your asyncio loop:
    server = uvicorn_server(app, "127.0.0.1", 8000)
    task = asyncio.create_task(server.serve())
    ...; server.should_exit = True; await task
    # or in a thread of its own:
    with HmiThread(app, "127.0.0.1", 8000) as running:
        ...

With `session=None` the app opens (and closes) its own Zenoh session from `settings.zenoh`;
a session passed in is shared and left open. See `hmi.server` and `docs/hmi.md`.
"""

from hmi.app import create_app
from hmi.server import HmiThread, uvicorn_server
from hmi.settings import HmiSettings

__all__ = ["HmiSettings", "HmiThread", "create_app", "uvicorn_server"]
