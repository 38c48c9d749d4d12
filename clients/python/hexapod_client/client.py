"""A client of hexapodd's JSON-lines protocol, standard library only.

One TCP connection; a reader thread matches replies to requests by id and hands
events to their subscriptions, so that requests may be made from several threads
and events arrive while a request waits. Values are in the protocol's units:
mm for x, y, z and leg lengths, degrees for theta, phi, psi.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import math
import os
import queue
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

__all__ = [
    "Client",
    "Event",
    "HexapodConnectionError",
    "HexapodError",
    "HexapodTimeout",
    "Reading",
    "Subscription",
]

log = logging.getLogger("hexapod_client")

AXES = ("x", "y", "z", "theta", "phi", "psi")

TOKEN_VARIABLE = "HEXAPOD_TOKEN"  # the token's environment variable when none is given


class HexapodError(Exception):
    """A request the daemon refused or that failed: ``reason`` is the daemon's code
    (OUT_OF_RANGE, NOT_ALLOWED, UNKNOWN_ATTRIBUTE, ...), ``desc`` its sentence."""

    def __init__(self, reason: str, desc: str):
        super().__init__(f"{reason}: {desc}")
        self.reason = reason
        self.desc = desc


class HexapodTimeout(HexapodError, TimeoutError):
    """No reply (or no event) within the timeout."""

    def __init__(self, desc: str):
        super().__init__("TIMEOUT", desc)


class HexapodConnectionError(HexapodError, ConnectionError):
    """Cannot connect, or the connection has ended."""

    def __init__(self, desc: str):
        super().__init__("CONNECTION", desc)


@dataclass(frozen=True)
class Reading:
    """An attribute's value as read: ``value``, the set value ``w_value`` (None when
    not writable), ``quality`` (VALID, INVALID, ALARM, WARNING, CHANGING) and
    ``time`` (s since the Unix epoch, when it was measured)."""

    value: Any
    w_value: Any
    quality: str
    time: float

    @classmethod
    def from_json(cls, data: Dict[str, Any]) -> "Reading":
        return cls(data.get("value"), data.get("w_value"), data.get("quality", ""), float(data.get("time") or 0.0))


@dataclass(frozen=True)
class Event:
    """A pushed value: ``kind`` is "change" or "periodic"; ``error`` is set (and the
    reading fields None) when the daemon could not read the attribute."""

    kind: str
    sub: int
    device: str
    attr: str
    value: Any = None
    w_value: Any = None
    quality: Optional[str] = None
    time: Optional[float] = None
    error: Optional[HexapodError] = None

    @classmethod
    def from_json(cls, data: Dict[str, Any]) -> "Event":
        error = None
        if "error" in data:
            e = data["error"] or {}
            error = HexapodError(e.get("reason", "UNKNOWN"), e.get("desc", ""))
        return cls(
            kind=data.get("event", ""),
            sub=int(data.get("sub") or 0),
            device=data.get("device", ""),
            attr=data.get("attr", ""),
            value=data.get("value"),
            w_value=data.get("w_value"),
            quality=data.get("quality"),
            time=data.get("time"),
            error=error,
        )


def _non_finite_path(value: Any, path: str = "") -> Optional[Tuple[str, float]]:
    """Where the first NaN or infinity in a request's fields is: ("arg.z", nan)."""
    if isinstance(value, float) and not math.isfinite(value):
        return path, value
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, (list, tuple)) else ()
    for key, item in items:
        found = _non_finite_path(item, f"{path}[{key}]" if isinstance(key, int) else f"{path}.{key}" if path else str(key))
        if found:
            return found
    return None


def _not_finite(op: str, fields: Dict[str, Any]) -> str:
    """The refusal of a request holding NaN or infinity, naming where: for MoveTo
    {"z": nan}, "MoveTo: z = nan is not a finite number (nothing was sent)"."""
    found = _non_finite_path(fields)
    what = fields.get("name") or (f"write {fields['attr']}" if "attr" in fields else op)
    if not found:
        return f"{what}: values must be finite numbers (nothing was sent)"
    path, value = found
    if path in ("arg", "value"):
        return f"{what}: {value} is not a finite number (nothing was sent)"
    for prefix in ("arg.", "value.", "arg", "value"):  # a command's argument, a write's value: what is inside
        if path.startswith(prefix):
            path = path[len(prefix):]
            break
    whole = fields.get("arg", fields.get("value"))
    if isinstance(whole, (list, tuple)) and len(whole) == 6 and path.startswith("[") and path.endswith("]"):
        path = AXES[int(path[1:-1])]  # six numbers are a pose: x, y, z, theta, phi, psi
    return f"{what}: {path} = {value} is not a finite number (nothing was sent)"


def _text_refusal(reason: str) -> Optional[HexapodError]:
    """The daemon's "ERROR PERMISSION_DENIED: ..." line (in ``reason`` after
    "HOST:PORT: ") as the HexapodError it stands for."""
    _, _, line = reason.partition(": ERROR ")
    code, colon, desc = line.partition(":")
    if not colon or not code or " " in code:
        return None
    return HexapodError(code, desc.strip())


_END = object()  # put in a subscription's queue when it ends


class Subscription:
    """Events of one subscription. Iterate over it (``for event in sub``), or call
    ``get(timeout)``; or give ``callback`` to ``Client.subscribe`` to have each event
    passed to it from the client's reader thread. ``close()`` unsubscribes; a
    subscription is also a context manager."""

    def __init__(self, client: "Client", sub: int, attrs: Sequence[str], callback: Optional[Callable[[Event], None]]):
        self._client = client
        self.id = sub
        self.attrs = list(attrs)
        self._callback = callback
        self._queue: "queue.Queue[Any]" = queue.Queue()
        self.closed = False

    def _deliver(self, event: Event) -> None:
        if self._callback is not None:
            try:
                self._callback(event)
            except Exception:  # a callback's bug must not stop the reader thread
                log.exception("subscription %d: the callback raised", self.id)
        else:
            self._queue.put(event)

    def _end(self) -> None:
        self.closed = True
        self._queue.put(_END)

    def get(self, timeout: Optional[float] = None) -> Event:
        """The next event; HexapodTimeout after ``timeout`` s, HexapodConnectionError
        when the subscription or the connection has ended."""
        try:
            item = self._queue.get(timeout=timeout)
        except queue.Empty:
            raise HexapodTimeout(f"no event on subscription {self.id} within {timeout} s") from None
        if item is _END:
            self._queue.put(_END)
            raise HexapodConnectionError(f"subscription {self.id} has ended")
        return item

    def __iter__(self) -> Iterator[Event]:
        while True:
            try:
                yield self.get(timeout=self._client.timeout)
            except HexapodConnectionError:
                return

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self._client._unsubscribe(self.id)
            finally:
                self._end()

    def __enter__(self) -> "Subscription":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class _Pending:
    def __init__(self, on_reply: Optional[Callable[[Dict[str, Any]], None]] = None):
        self.done = threading.Event()
        self.reply: Optional[Dict[str, Any]] = None
        self.error: Optional[HexapodError] = None
        self.on_reply = on_reply


class Client:
    """A connection to hexapodd.

    >>> with Client("127.0.0.1", 5025) as c:
    ...     c.move_to(z=0.1, wait=True)
    ...     print(c.read("z")["z"].value)

    ``device`` names the device of every request (default: the daemon's only one);
    ``timeout`` is the default, in seconds, for replies and for waits. ``token``
    (default: the environment variable HEXAPOD_TOKEN) is sent with ``login`` on
    every connect, and never logged nor shown in ``repr``; a refused token raises
    HexapodError("PERMISSION_DENIED", ...) from the constructor (or ``connect()``).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 5025, *, device: Optional[str] = None,
                 timeout: float = 10.0, connect: bool = True, token: Optional[str] = None):
        self.host = host
        self.port = port
        self.device = device
        self.timeout = timeout
        if token is None:
            token = os.environ.get(TOKEN_VARIABLE) or None
            self._token_source = TOKEN_VARIABLE
        else:
            self._token_source = "token="
        self._token = token
        self.user: Optional[str] = None  # who the daemon says this connection is, after a login
        self.role: Optional[str] = None
        self._sock: Optional[socket.socket] = None
        self._reader: Optional[threading.Thread] = None
        self._lock = threading.Lock()  # guards _pending, _subs and sending
        self._pending: Dict[int, _Pending] = {}
        self._subs: Dict[int, Subscription] = {}
        self._ids = itertools.count(1)
        self._closed_reason: Optional[str] = None
        if connect:
            self.connect()

    # ---- connection ------------------------------------------------------------

    def connect(self) -> None:
        """Connects (again) and logs in when there is a token; raises
        HexapodConnectionError when it cannot connect, HexapodError (the daemon's
        reason, PERMISSION_DENIED) when the daemon refuses the token or the client."""
        self.close()
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.timeout)
        except OSError as e:
            raise HexapodConnectionError(f"cannot connect to {self.host}:{self.port}: {e}") from None
        sock.settimeout(None)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        self._closed_reason = None
        self._reader = threading.Thread(target=self._read_loop, args=(sock,), name="hexapod-client-reader", daemon=True)
        self._reader.start()
        self.user = self.role = None
        if self._token:
            try:
                self.login(self._token)
            except HexapodError as e:
                turned_away = self._closed_reason is not None  # not the token: the address (or the connection)
                self.close()
                if turned_away or isinstance(e, (HexapodConnectionError, HexapodTimeout)):
                    raise
                raise HexapodError(e.reason, f"{self.host}:{self.port} refused the token of {self._token_source}: "
                                             f"{self._without_token(e.desc)}") from None

    def login(self, token: str) -> Dict[str, str]:
        """Takes the role ``token`` gives on this connection (and on reconnects);
        returns {"user", "role"}. HexapodError("PERMISSION_DENIED") when unknown."""
        reply = self.request("login", token=token)
        self._token = token
        self.user = reply.get("user")
        self.role = reply.get("role")
        return {"user": self.user, "role": self.role}

    def _without_token(self, text: str) -> str:
        return text.replace(self._token, "****") if self._token else text

    def __repr__(self) -> str:
        who = f", user={self.user!r}" if self.user else ""
        return f"Client({self.host!r}, {self.port}{who})"

    def close(self) -> None:
        """Ends the connection. Requests afterwards (and any still waiting for a reply)
        raise HexapodConnectionError saying that this client closed it."""
        with self._lock:
            sock, self._sock = self._sock, None
            if sock is not None:
                # Said before the socket goes, so the reader thread's end of the
                # connection (and every waiting request) names the real cause.
                self._closed_reason = self._closed_by_client()
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            sock.close()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=5)
        self._reader = None

    def _closed_by_client(self) -> str:
        return (f"the connection to {self.host}:{self.port} was closed by this client (close()); "
                f"create a new Client (or call connect())")

    @property
    def connected(self) -> bool:
        return self._sock is not None and self._closed_reason is None

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _read_loop(self, sock: socket.socket) -> None:
        reason = "the daemon closed the connection"
        try:
            with sock.makefile("rb") as stream:
                for raw in stream:
                    if raw.startswith(b"ERROR "):
                        # A connection the daemon does not let in: one text line, then it closes.
                        reason = raw.decode(errors="replace").strip()
                        continue
                    try:
                        message = json.loads(raw)
                    except ValueError:
                        log.warning("not JSON from hexapodd: %r", raw[:200])
                        continue
                    if not isinstance(message, dict):
                        continue
                    if "event" in message:
                        if message.get("event") == "closing":
                            reason = (message.get("error") or {}).get("desc", reason)
                            continue
                        self._dispatch_event(message)
                    else:
                        self._dispatch_reply(message)
        except (OSError, ValueError):
            pass
        self._connection_ended(f"{self.host}:{self.port}: {reason}")

    def _dispatch_reply(self, message: Dict[str, Any]) -> None:
        with self._lock:
            pending = self._pending.pop(message.get("id"), None)
        if pending is None:
            return
        if message.get("ok"):
            pending.reply = message
            if pending.on_reply is not None:
                # Runs before the next line is read: a subscription exists before its first event.
                pending.on_reply(message)
        else:
            error = message.get("error") or {}
            pending.error = HexapodError(error.get("reason", "UNKNOWN"), error.get("desc", ""))
        pending.done.set()

    def _dispatch_event(self, message: Dict[str, Any]) -> None:
        with self._lock:
            sub = self._subs.get(message.get("sub"))
        if sub is not None:
            sub._deliver(Event.from_json(message))

    def _connection_ended(self, reason: str) -> None:
        with self._lock:
            if self._closed_reason == self._closed_by_client():
                reason = self._closed_reason  # close(): not the daemon's doing
            self._closed_reason = reason
            pending, self._pending = self._pending, {}
            subs, self._subs = self._subs, {}
        refusal = _text_refusal(reason)
        for p in pending.values():
            p.error = refusal or HexapodConnectionError(reason)
            p.done.set()
        for s in subs.values():
            s._end()

    # ---- requests --------------------------------------------------------------

    def request(self, op: str, timeout: Optional[float] = None, _on_reply=None, **fields: Any) -> Dict[str, Any]:
        """Sends one request ({"op": op, **fields}) and returns the reply object.
        Raises HexapodError with the daemon's reason when it says "ok": false."""
        timeout = self.timeout if timeout is None else timeout
        message = {"op": op}
        if self.device and "device" not in fields and op not in ("list", "ping", "help", "stats", "quit", "login"):
            message["device"] = self.device
        message.update({k: v for k, v in fields.items() if v is not None})
        pending = _Pending(_on_reply)
        with self._lock:
            if self._sock is None or self._closed_reason is not None:
                raise (_text_refusal(self._closed_reason or "")
                       or HexapodConnectionError(self._closed_reason or f"not connected to {self.host}:{self.port}"))
            request_id = next(self._ids)
            message["id"] = request_id
            self._pending[request_id] = pending
            try:
                self._sock.sendall((json.dumps(message, allow_nan=False) + "\n").encode())
            except (OSError, ValueError) as e:
                self._pending.pop(request_id, None)
                if isinstance(e, ValueError):
                    raise HexapodError("INVALID_VALUE", _not_finite(op, fields)) from None
                raise HexapodConnectionError(f"cannot send to {self.host}:{self.port}: {e}") from None
        if not pending.done.wait(timeout):
            with self._lock:
                self._pending.pop(request_id, None)
            raise HexapodTimeout(f"no reply from {self.host}:{self.port} within {timeout} s to {op}")
        if pending.error is not None:
            raise pending.error
        return pending.reply or {}

    def ping(self) -> float:
        """The daemon's clock (s since the Unix epoch)."""
        return float(self.request("ping").get("time", 0.0))

    def read(self, *attrs: str, timeout: Optional[float] = None) -> Dict[str, Reading]:
        """Readings by name; every attribute when none is named."""
        reply = self.request("read", timeout=timeout, attrs=list(attrs) if attrs else None)
        return {name: Reading.from_json(data) for name, data in reply.get("values", {}).items()}

    def read_value(self, attr: str, timeout: Optional[float] = None) -> Any:
        return self.read(attr, timeout=timeout)[attr].value

    def position(self, timeout: Optional[float] = None) -> Dict[str, float]:
        """The six axes' readback values (mm, deg)."""
        readings = self.read(*AXES, timeout=timeout)
        return {axis: readings[axis].value for axis in AXES}

    def write(self, attr: str, value: Any, timeout: Optional[float] = None) -> None:
        self.request("write", timeout=timeout, attr=attr, value=value)

    def command(self, name: str, arg: Any = None, timeout: Optional[float] = None) -> Any:
        """Runs a command; its result (None when it has none)."""
        return self.request("command", timeout=timeout, name=name, arg=arg).get("result")

    def state(self) -> str:
        return self.request("state").get("state", "UNKNOWN")

    def status(self) -> str:
        return self.request("status").get("status", "")

    def info(self, *names: str) -> Dict[str, Any]:
        """Attribute and command descriptions (units, limits, ...)."""
        return self.request("info", attrs=list(names) if names else None)

    def list(self) -> List[Dict[str, Any]]:
        """The daemon's devices with their state, attributes and commands."""
        return self.request("list").get("devices", [])

    # ---- locks -------------------------------------------------------------------

    def lock(self, device: Optional[str] = None) -> str:
        """Reserves the device (default: the client's) for this connection until
        ``unlock`` or the connection ends: other clients' writes and moves get
        LOCKED, their Stop and Abort still work. Needs the operator role. Raises
        HexapodError("LOCKED") naming the holder when another connection has it.
        Returns the device's name."""
        return self.request("lock", device=device).get("device", device or self.device or "")

    def unlock(self, device: Optional[str] = None) -> str:
        """Releases this connection's lock on the device; returns its name."""
        return self.request("unlock", device=device).get("device", device or self.device or "")

    @contextlib.contextmanager
    def locked(self, device: Optional[str] = None) -> Iterator[str]:
        """``with client.locked():`` holds the device's lock for the block and
        releases it however the block ends (a connection that has ended has
        already lost it)."""
        name = self.lock(device)
        try:
            yield name
        finally:
            if self.connected:
                try:
                    self.unlock(device)
                except HexapodConnectionError:
                    pass

    # ---- motion ------------------------------------------------------------------

    def move_to(self, wait: bool = False, timeout: Optional[float] = None, **axes: float) -> Any:
        """Absolute move of the named axes (mm, deg); returns the plan. With
        ``wait``, returns once the move has completed (see wait_until_idle)."""
        plan = self.command("MoveTo", dict(axes))
        if wait:
            self.wait_until_idle(timeout)
        return plan

    def move_relative(self, wait: bool = False, timeout: Optional[float] = None, **axes: float) -> Any:
        plan = self.command("MoveRelative", dict(axes))
        if wait:
            self.wait_until_idle(timeout)
        return plan

    def check_move(self, **axes: float) -> Dict[str, Any]:
        """Whether the pose is reachable (``reachable``, ``reasons``, ``duration_s``); moves nothing."""
        return self.command("CheckMove", dict(axes))

    def stop(self) -> None:
        self.command("Stop")

    def abort(self) -> None:
        self.command("Abort")

    def home(self, wait: bool = False, timeout: Optional[float] = None) -> None:
        self.command("Home")
        if wait:
            self.wait_until_idle(timeout)

    def wait_until_idle(self, timeout: Optional[float] = None, poll: float = 0.01) -> str:
        """Waits until the state is no longer MOVING and returns it. Raises
        HexapodError (MOVE_FAILED) when the device ends in FAULT or ALARM, and
        HexapodTimeout when it still moves after ``timeout`` s (default: 60 s)."""
        deadline = time.monotonic() + (60.0 if timeout is None else timeout)
        while True:
            state = self.state()
            if state != "MOVING":
                break
            if time.monotonic() > deadline:
                raise HexapodTimeout(f"still MOVING after {timeout} s")
            time.sleep(poll)
        if state in ("FAULT", "ALARM"):
            raise HexapodError("MOVE_FAILED", f"the device is {state}: {self.status()}")
        return state

    # ---- events ------------------------------------------------------------------

    def subscribe(self, attrs: Sequence[str] | str, event: str = "change", *, period: Optional[float] = None,
                  abs_change: Optional[float] = None, rel_change: Optional[float] = None,
                  callback: Optional[Callable[[Event], None]] = None) -> Subscription:
        """Subscribes to events of ``attrs``: ``event="change"`` (optionally with
        ``abs_change``/``rel_change`` thresholds) or ``"periodic"`` every ``period``
        s. With ``callback``, each Event is passed to it (from the reader thread);
        otherwise iterate over the returned Subscription."""
        if isinstance(attrs, str):
            attrs = [attrs]
        if event not in ("change", "periodic"):
            raise ValueError('event must be "change" or "periodic"')
        holder: Dict[str, Subscription] = {}

        def register(reply: Dict[str, Any]) -> None:
            sub = Subscription(self, int(reply["sub"]), attrs, callback)
            holder["sub"] = sub
            with self._lock:
                self._subs[sub.id] = sub

        self.request("subscribe", _on_reply=register, attrs=list(attrs), event=event,
                     period=period if event == "periodic" else None, abs_change=abs_change, rel_change=rel_change)
        return holder["sub"]

    def _unsubscribe(self, sub: int) -> None:
        with self._lock:
            self._subs.pop(sub, None)
        if not self.connected:
            return
        if threading.current_thread() is self._reader:
            # From a callback: the reader thread cannot wait for its own reply.
            with self._lock:
                request_id = next(self._ids)
                try:
                    self._sock.sendall((json.dumps({"id": request_id, "op": "unsubscribe", "sub": sub}) + "\n").encode())
                except OSError:
                    pass
            return
        self.request("unsubscribe", sub=sub)
