#!/usr/bin/env python3
"""Dashboard clients that do what the page at `GET /` does, without a browser.

Each client, like `crates/orientd/dashboard/app.js` with one stream chosen:
loads the page and its files once; then polls `/v1/dashboard/health` every
2 s and `/v1/dashboard/streams?offset=0&limit=50` every 1 s (one request in
flight each, keep-alive, as `fetch` does); holds the chosen stream's attitude
WebSocket (`/v1/streams/{id}/ws?max_hz=30`, subprotocol `orientd.v1`, plus
`bearer.TOKEN` with a token) and decodes every push as JSON; and, while the
socket is open, polls `/v1/streams/{id}/forces` every 200 ms. A closed socket
is reopened after 0.5 s.

  dashboard_client.py URL STREAM [STREAM ...] [--token T]

One client per STREAM. Runs until SIGTERM or SIGINT, then prints one JSON line
with what was done (requests and failures by kind, WebSocket messages) and
exits 0, or 1 if a client never got its WebSocket open. Needs the PyPI
package `websockets` (the bench script makes a venv with it).
"""

import argparse
import http.client
import json
import signal
import sys
import threading
import time
import urllib.parse

from websockets.sync.client import connect

ASSETS = [
    "/", "/dashboard/app.js", "/dashboard/api.js", "/dashboard/scene.js",
    "/dashboard/plots.js", "/dashboard/style.css", "/dashboard/three.module.js",
    "/dashboard/three.core.js", "/dashboard/OrbitControls.js",
    "/dashboard/uPlot.esm.js", "/dashboard/uPlot.min.css",
    "/dashboard/favicon.svg",
]

stop = threading.Event()
lock = threading.Lock()
counts = {}


def count(key, n=1):
    with lock:
        counts[key] = counts.get(key, 0) + n


class Http:
    """One keep-alive connection, reopened after a failure."""

    def __init__(self, host, port, token):
        self.host, self.port, self.token = host, port, token
        self.conn = None

    def get(self, path, kind):
        headers = {"Accept": "application/json"}
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        try:
            if self.conn is None:
                self.conn = http.client.HTTPConnection(self.host, self.port, timeout=10)
            self.conn.request("GET", path, headers=headers)
            r = self.conn.getresponse()
            body = r.read()
            if r.status == 200:
                if kind != "asset":
                    json.loads(body)
                count(kind)
            else:
                count(f"{kind}_status_{r.status}")
        except (OSError, http.client.HTTPException, ValueError):
            count(f"{kind}_failed")
            if self.conn is not None:
                self.conn.close()
            self.conn = None


def every(period_s, fn):
    """Calls fn every period_s (the next call waits for the previous one)."""
    next_at = time.monotonic()
    while not stop.is_set():
        fn()
        next_at += period_s
        stop.wait(max(0.0, next_at - time.monotonic()))


def client(url, stream, token, opened):
    u = urllib.parse.urlsplit(url)
    host, port = u.hostname, u.port or 80
    page = Http(host, port, token)
    for a in ASSETS:
        page.get(a, "asset")
    sid = urllib.parse.quote(stream, safe="")
    live = threading.Event()
    workers = [
        threading.Thread(target=every, args=(2.0, lambda h=Http(host, port, token): h.get("/v1/dashboard/health", "health")), daemon=True),
        threading.Thread(target=every, args=(1.0, lambda h=Http(host, port, token): h.get("/v1/dashboard/streams?offset=0&limit=50", "list")), daemon=True),
        threading.Thread(target=every, args=(0.2, lambda h=Http(host, port, token): live.is_set() and h.get(f"/v1/streams/{sid}/forces", "forces")), daemon=True),
    ]
    for w in workers:
        w.start()
    protocols = ["orientd.v1"] + ([f"bearer.{token}"] if token else [])
    ws_url = f"ws://{host}:{port}/v1/streams/{sid}/ws?max_hz=30"
    while not stop.is_set():
        try:
            with connect(ws_url, subprotocols=protocols, open_timeout=10, max_size=None) as ws:
                opened.add(stream)
                live.set()
                count("ws_open")
                while not stop.is_set():
                    try:
                        msg = ws.recv(timeout=0.5)
                    except TimeoutError:
                        continue
                    json.loads(msg)
                    count("ws_message")
        except Exception:  # refused, closed, daemon gone: retry as the page does
            count("ws_closed")
        live.clear()
        stop.wait(0.5)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url")
    p.add_argument("streams", nargs="+")
    p.add_argument("--token")
    a = p.parse_args()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.set())
    opened = set()
    started = time.monotonic()
    threads = [threading.Thread(target=client, args=(a.url, s, a.token, opened), daemon=True) for s in a.streams]
    for t in threads:
        t.start()
    while not stop.is_set():
        stop.wait(0.5)
    for t in threads:
        t.join(timeout=2)
    with lock:
        out = dict(sorted(counts.items()))
    out["clients"] = len(a.streams)
    out["ws_opened_by"] = len(opened)
    out["seconds"] = round(time.monotonic() - started, 1)
    print(json.dumps(out), flush=True)
    sys.exit(0 if len(opened) == len(a.streams) else 1)


if __name__ == "__main__":
    main()
