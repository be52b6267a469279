"""Creates the streams the wrk scripts write to (wrk's request() order is not
reliable enough to create them itself): create_streams.py HOST:PORT PREFIX
THREADS CYCLES creates PREFIX-<t>-<c> for t in 1..THREADS, c in 1..CYCLES."""
import http.client
import sys

addr, prefix, threads, cycles = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
host, port = addr.rsplit(":", 1)
conn = http.client.HTTPConnection(host, int(port))
for t in range(1, threads + 1):
    for c in range(1, cycles + 1):
        conn.request("PUT", f"/v1/streams/{prefix}-{t}-{c}", body='{"history_s": 1.0}',
                     headers={"Content-Type": "application/json"})
        r = conn.getresponse()
        r.read()
        if r.status not in (200, 201):
            sys.exit(f"PUT {prefix}-{t}-{c}: {r.status}")
