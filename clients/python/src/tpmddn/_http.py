"""JSON over HTTP with the standard library (urllib), and a server-sent events reader."""

from __future__ import annotations

import json
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Iterator, Optional


class ApiError(RuntimeError):
    """An error answer of a REST API: the HTTP `status`, the error `code` (`InvalidArgument`,
    `NotFound`, ...) and its `message`."""

    def __init__(self, status: int, code: str, message: str, url: str):
        super().__init__(f"HTTP {status} {code}: {message} ({url})")
        self.status = status
        self.code = code
        self.message = message
        self.url = url


class RestClient:
    """The base of the REST wrappers: `base_url` (`http://host:port`), an optional bearer
    token, a timeout in seconds."""

    def __init__(self, base_url: str, token: Optional[str] = None, timeout: float = 30.0):
        if "://" not in base_url:
            base_url = "http://" + base_url
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.timeout = timeout

    def url(self, path: str, query: Optional[dict[str, Any]] = None) -> str:
        url = self.base_url + path
        if query:
            items = {}
            for k, v in query.items():
                if v is None or v == "" or v is False:
                    continue
                items[k] = "true" if v is True else v
            if items:
                url += "?" + urllib.parse.urlencode(items)
        return url

    def _request(self, method: str, path: str, body: Any = None, query: Optional[dict[str, Any]] = None,
                 accept: str = "application/json", timeout: Optional[float] = None):
        url = self.url(path, query)
        data = None
        headers = {"accept": accept}
        if body is not None:
            data = json.dumps(body).encode("utf-8")
            headers["content-type"] = "application/json"
        if self.token:
            headers["authorization"] = f"Bearer {self.token}"
        req = urllib.request.Request(url, data=data, method=method, headers=headers)
        try:
            return urllib.request.urlopen(req, timeout=self.timeout if timeout is None else timeout)
        except urllib.error.HTTPError as e:
            raw = e.read()
            code, message = e.reason or "", raw.decode("utf-8", "replace")
            try:
                err = json.loads(raw)
                code, message = err.get("code", code), err.get("message", message)
            except ValueError:
                pass
            raise ApiError(e.code, str(code), str(message), url) from None

    def get_json(self, path: str, **query: Any) -> Any:
        with self._request("GET", path, query=query) as r:
            return json.loads(r.read())

    def post_json(self, path: str, body: Any = None, **query: Any) -> Any:
        with self._request("POST", path, body=body if body is not None else {}, query=query) as r:
            return json.loads(r.read())

    def get_bytes(self, path: str, **query: Any) -> tuple[bytes, dict[str, str]]:
        with self._request("GET", path, query=query, accept="*/*") as r:
            return r.read(), dict(r.headers.items())

    def events(self, path: str, timeout: Optional[float] = None, **query: Any) -> Iterator[dict[str, Any]]:
        """The server-sent events of `path`: dicts {"event", "id", "data"} (`data` parsed as
        JSON when it is JSON), until the server closes the stream."""
        with self._request("GET", path, query=query, accept="text/event-stream", timeout=timeout) as r:
            yield from parse_sse(r)


def parse_sse(lines) -> Iterator[dict[str, Any]]:
    """Events of an SSE byte stream (an iterable of lines)."""
    event, ident, data = "message", None, []
    for raw in lines:
        line = raw.decode("utf-8").rstrip("\r\n") if isinstance(raw, bytes) else raw.rstrip("\r\n")
        if not line:
            if data:
                text = "\n".join(data)
                try:
                    payload: Any = json.loads(text)
                except ValueError:
                    payload = text
                yield {"event": event, "id": ident, "data": payload}
            event, data = "message", []
            continue
        if line.startswith(":"):
            continue  # a comment (keep-alive)
        name, _, value = line.partition(":")
        if value.startswith(" "):
            value = value[1:]
        if name == "event":
            event = value
        elif name == "data":
            data.append(value)
        elif name == "id":
            ident = value
