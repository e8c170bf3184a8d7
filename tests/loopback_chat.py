"""A real OpenAI-style chat-completions server on 127.0.0.1, scripted per request, for client tests:
the fault injector of the LLM client's tests.

Each request takes the next behaviour from the script (the last one repeats):

- ``("ok", content)`` answers with ``content`` as the assistant message;
- ``("slow", seconds, content)`` waits first;
- ``("trickle", interval, content)`` sends the headers at once, then the body one byte per
  ``interval`` seconds;
- ``("status", code)``, ``("status", code, {header: value})`` or ``("status", code, headers,
  message)`` answers an HTTP error (with ``message`` in its JSON body);
- ``("raw", body)`` answers ``body`` as-is (not a completion);
- ``("huge", nbytes, declared)`` answers a completion of ``nbytes`` bytes, with a
  ``Content-Length`` when ``declared``, else ended by closing the connection;
- ``("encoded", encoding, body)`` answers the bytes ``body`` (already compressed) with
  ``Content-Encoding: encoding``;
- ``("echo", template)`` answers ``template`` with ``{key}`` replaced by the request's bearer token
  (a server that echoes the API key), and puts the key in a response header too.

Every request is recorded (path, headers, parsed JSON body, arrival time on ``time.monotonic``).
"""

from __future__ import annotations

import json
import threading
import time
import zlib
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


def completion(content: str) -> bytes:
    body = {"id": "cmpl-1", "object": "chat.completion", "model": "loopback",
            "choices": [{"index": 0, "finish_reason": "stop",
                         "message": {"role": "assistant", "content": content}}]}
    return json.dumps(body).encode()


def gzip_bomb(nbytes: int) -> bytes:
    """A gzip completion that inflates to about ``nbytes``, made without holding them."""
    pack = zlib.compressobj(9, zlib.DEFLATED, zlib.MAX_WBITS | 16)
    head, tail = completion("\0").split(b"\\u0000")
    block = b"x" * (1 << 20)
    parts = [pack.compress(head)] + [pack.compress(block) for _ in range(nbytes >> 20)]
    return b"".join([*parts, pack.compress(tail), pack.flush()])


class ChatServer:
    def __init__(self) -> None:
        self.script: list[tuple] = [("ok", "{}")]
        self.requests: list[dict] = []
        self._lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length", 0))
                raw = self.rfile.read(length)
                with server._lock:
                    server.requests.append({"path": self.path, "headers": dict(self.headers),
                                            "body": json.loads(raw or b"null"),
                                            "time": time.monotonic()})
                    step = server.script.pop(0) if len(server.script) > 1 else server.script[0]
                kind = step[0]
                if kind == "slow":
                    time.sleep(step[1])
                    step = ("ok", step[2])
                    kind = "ok"
                key = self.headers.get("Authorization", "").removeprefix("Bearer ")
                if kind == "status":
                    message = step[3] if len(step) > 3 else "scripted failure"
                    self._send(step[1], json.dumps({"error": {"message": message}}).encode(),
                               step[2] if len(step) > 2 else {})
                elif kind == "raw":
                    self._send(200, step[1].encode())
                elif kind == "trickle":
                    self._send(200, completion(step[2]), interval=step[1])
                elif kind == "huge":
                    filler = "x" * step[1]
                    self._send(200, completion(filler), declare=step[2])
                elif kind == "encoded":
                    self._send(200, step[2], {"Content-Encoding": step[1]})
                elif kind == "echo":
                    self._send(200, completion(step[1].replace("{key}", key)), {"X-Echo": key})
                else:
                    self._send(200, completion(step[1]))

            def _send(self, code: int, payload: bytes, headers: dict | None = None,
                      interval: float = 0.0, declare: bool = True) -> None:
                try:
                    self.send_response(code)
                    self.send_header("Content-Type", "application/json")
                    for name, value in (headers or {}).items():
                        self.send_header(name, value)
                    if declare:
                        self.send_header("Content-Length", str(len(payload)))
                    self.end_headers()
                    if not interval:
                        self.wfile.write(payload)
                        return
                    for i in range(len(payload)):
                        self.wfile.write(payload[i:i + 1])
                        self.wfile.flush()
                        time.sleep(interval)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client gave up (timeout test)

            def log_message(self, *args) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self._thread = threading.Thread(target=self.httpd.serve_forever,
                                        kwargs={"poll_interval": 0.02}, daemon=True)

    def __enter__(self) -> ChatServer:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
