"""A hexapod as a device in the manner of bluesky/ophyd, without depending on them.

``Hexapod`` moves all six axes together (``set({"z": 0.1, "x": 1})``); its axes
``hexapod.x`` ... ``hexapod.psi`` are positioners of their own (``hexapod.z.set(0.1)``).
``set()`` returns a ``MoveStatus`` that completes when the daemon reports the move
complete (ON, inside the static thresholds), or fails with the daemon's reason.
``read()``/``describe()`` follow ophyd's dictionaries ({name: {"value", "timestamp"}},
{name: {"source", "dtype", "shape", "units", ...}}), so a RunEngine can use the
hexapod in plans such as ``scan([det], hexapod.z, -0.1, 0.1, 11)``.

``fly()`` runs the device's fly scan (docs/fly-scans.md) and returns one row per
trigger; ``record()`` and ``recorded_data()`` drive the device's data recorder.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

from .client import AXES, Client, HexapodError, HexapodTimeout

__all__ = ["FlyScanError", "FlyScanResult", "Hexapod", "HexapodAxis", "MoveStatus", "RecordedData"]

_UNITS = {"x": "mm", "y": "mm", "z": "mm", "theta": "deg", "phi": "deg", "psi": "deg"}


class MoveStatus:
    """The outcome of a move, as ophyd's StatusBase: ``done``, ``success``,
    ``wait(timeout)``, ``add_callback(fn)`` (fn(status) once done), ``exception()``."""

    def __init__(self, target: Mapping[str, float], timeout: Optional[float] = None, settle_time: float = 0.0):
        self.target = dict(target)
        self.timeout = timeout
        self.settle_time = settle_time
        self.start_time = time.time()
        self.finish_time: Optional[float] = None
        self.result: Optional[str] = None  # the daemon's last-move result text
        self._done = threading.Event()
        self._success = False
        self._exception: Optional[BaseException] = None
        self._callbacks: List[Callable[["MoveStatus"], None]] = []
        self._lock = threading.Lock()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    @property
    def success(self) -> bool:
        return self._done.is_set() and self._success

    @property
    def elapsed(self) -> float:
        return (self.finish_time or time.time()) - self.start_time

    def exception(self, timeout: Optional[float] = None) -> Optional[BaseException]:
        self._done.wait(timeout)
        return self._exception

    def wait(self, timeout: Optional[float] = None) -> None:
        """Blocks until done; raises the failure's exception, or HexapodTimeout."""
        if not self._done.wait(timeout):
            raise HexapodTimeout(f"the move to {self.target} is not done after {timeout} s")
        if self._exception is not None:
            raise self._exception

    def add_callback(self, callback: Callable[["MoveStatus"], None]) -> None:
        with self._lock:
            if not self._done.is_set():
                self._callbacks.append(callback)
                return
        callback(self)

    @property
    def callbacks(self) -> List[Callable[["MoveStatus"], None]]:
        return list(self._callbacks)

    def _finish(self, success: bool, exception: Optional[BaseException] = None, result: Optional[str] = None) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self._success = success
            self._exception = exception
            self.result = result
            self.finish_time = time.time()
            self._done.set()
            callbacks, self._callbacks = self._callbacks, []
        for callback in callbacks:
            try:
                callback(self)
            except Exception:  # as ophyd: a callback's failure does not change the status
                pass

    def __repr__(self) -> str:
        state = "done" if self.done else "moving"
        return f"MoveStatus(target={self.target}, {state}, success={self.success})"


@dataclass(frozen=True)
class FlyScanResult:
    """A fly scan as the device reports it (its ``fly_scan`` attribute).

    ``rows``: one dict per trigger fired, ``{"time": s from the first trigger (the
    device's clock), "x": mm, ..., "psi": deg}`` (the pose at the trigger, from the
    recorder); ``state``: "done", "stopped" or "failed", with the device's ``message``;
    ``recorded``: ``{"from", "to"}``, the line's span on the drive clock, for
    ``Hexapod.recorded_data``; ``info``: the whole attribute (run-up, durations ...)."""

    state: str
    message: str
    columns: List[str]
    rows: List[Dict[str, Optional[float]]]
    recorded: Dict[str, Optional[float]] = field(default_factory=dict)
    info: Dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "FlyScanResult":
        columns = list(data.get("columns") or [])
        rows = [dict(zip(columns, row)) for row in data.get("rows") or []]
        return cls(str(data.get("state", "")), str(data.get("message", "")), columns, rows,
                   dict(data.get("recorded") or {}), dict(data))


class FlyScanError(HexapodError):
    """A fly scan that did not end "done" (stopped by a Stop or Abort, or failed):
    ``result`` holds what it did, the rows of the triggers fired until then."""

    def __init__(self, result: FlyScanResult, state: str):
        super().__init__("MOVE_FAILED", f"the fly scan ended {result.state}: {result.message}; the device is {state}")
        self.result = result


@dataclass(frozen=True)
class RecordedData:
    """Rows of the device's data recorder: ``columns`` (time and plan_time on the
    drive clock in s, the six axes, their set values ``x_set`` ..., the legs'
    encoders ``leg1`` ... and errors ``leg1_error`` ...), their ``units``, and
    ``rows`` as lists in column order (None where a value is absent)."""

    columns: List[str]
    units: List[str]
    rows: List[List[Optional[float]]]

    def column(self, name: str) -> List[Optional[float]]:
        """One column's values, row by row."""
        index = self.columns.index(name)
        return [row[index] for row in self.rows]


class Hexapod:
    """The six axes of a hexapodd device as one ophyd-like device.

    ``Hexapod(client)`` or ``Hexapod(host="...", port=5025, token=...)``. ``name``
    prefixes the keys of read()/describe() ("hexapod_z"); ``settle_time`` s are
    waited after each move before its status completes; ``timeout`` (s) fails a
    move that takes longer. ``lock()``, ``unlock()`` and ``with hexapod.locked():``
    reserve the device for this connection (Client.lock).
    """

    def __init__(self, client: Optional[Client] = None, *, name: str = "hexapod", host: str = "127.0.0.1",
                 port: int = 5025, device: Optional[str] = None, settle_time: float = 0.0,
                 timeout: Optional[float] = 600.0, poll_period: float = 0.01, token: Optional[str] = None):
        self.client = client if client is not None else Client(host, port, device=device, token=token)
        self.name = name
        self.parent = None
        self.settle_time = settle_time
        self.timeout = timeout
        self.poll_period = poll_period
        self._info: Optional[Dict[str, Any]] = None
        self._active: Optional[MoveStatus] = None
        for axis in AXES:
            setattr(self, axis, HexapodAxis(self, axis))
        self.component_names = AXES

    # ---- ophyd's interface --------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self.client.connected

    @property
    def position(self) -> Dict[str, float]:
        return self.client.position()

    @property
    def hints(self) -> Dict[str, List[str]]:
        return {"fields": [f"{self.name}_{axis}" for axis in AXES]}

    def set(self, value: Union[Mapping[str, float], Sequence[float]], **kwargs: Any) -> MoveStatus:
        """Starts a move: a mapping of axes ({"z": 0.1}) or six numbers (x, y, z mm,
        theta, phi, psi deg). A refusal raises HexapodError at once."""
        if isinstance(value, Mapping):
            target = {str(k): float(v) for k, v in value.items()}
        else:
            numbers = [float(v) for v in value]
            if len(numbers) != 6:
                raise ValueError("a position is six numbers: x, y, z (mm), theta, phi, psi (deg)")
            target = dict(zip(AXES, numbers))
        return self._move(target, kwargs.get("timeout", self.timeout))

    def stop(self, *, success: bool = False) -> None:
        """Stops motion (orderly). The active move's status fails unless ``success``."""
        active = self._active
        self.client.stop()
        if active is not None and success:
            active._finish(True, result="stopped")

    def read(self) -> "OrderedDict[str, Dict[str, Any]]":
        readings = self.client.read(*AXES)
        return OrderedDict(
            (f"{self.name}_{axis}", {"value": readings[axis].value, "timestamp": readings[axis].time}) for axis in AXES)

    def describe(self) -> "OrderedDict[str, Dict[str, Any]]":
        present = self._present_limits(*AXES)
        return OrderedDict((f"{self.name}_{axis}", getattr(self, axis)._description(present[axis])) for axis in AXES)

    @property
    def moving(self) -> bool:
        """Whether any axis changes along the present path (ophyd's ``moving``)."""
        return any(self._moving())

    def read_configuration(self) -> "OrderedDict[str, Dict[str, Any]]":
        readings = self.client.read("velocity", "acceleration", "pivot")
        return OrderedDict((f"{self.name}_{attr}", {"value": r.value, "timestamp": r.time}) for attr, r in readings.items())

    def describe_configuration(self) -> "OrderedDict[str, Dict[str, Any]]":
        source = f"hexapodd://{self.client.host}:{self.client.port}/{self._device_name()}"
        return OrderedDict([
            (f"{self.name}_velocity", {"source": f"{source}/velocity", "dtype": "number", "shape": [], "units": "mm/s"}),
            (f"{self.name}_acceleration",
             {"source": f"{source}/acceleration", "dtype": "number", "shape": [], "units": "mm/s^2"}),
            (f"{self.name}_pivot", {"source": f"{source}/pivot", "dtype": "array", "shape": [3], "units": "mm"}),
        ])

    def trigger(self) -> MoveStatus:
        """Readings are always current: a status that is already done."""
        status = MoveStatus({})
        status._finish(True, result="triggered")
        return status

    def destroy(self) -> None:
        self.client.close()

    # ---- frames, user limits, stored positions, reach (docs/frames.md) ---------------

    @property
    def user_frame(self) -> List[float]:
        """The user frame U in the machine frame: [x, y, z mm, theta, phi, psi deg]."""
        return self.client.read("user_frame")["user_frame"].value

    @user_frame.setter
    def user_frame(self, frame: Sequence[float]) -> None:
        self.client.write("user_frame", [float(v) for v in frame])

    @property
    def object_frame(self) -> List[float]:
        """The object frame O in the platform frame: rotations turn about its origin."""
        return self.client.read("object_frame")["object_frame"].value

    @object_frame.setter
    def object_frame(self, frame: Sequence[float]) -> None:
        self.client.write("object_frame", [float(v) for v in frame])

    @property
    def user_limits(self) -> Dict[str, List[float]]:
        """Limits of your own, {axis: [min, max]} in the user frame; {} for none."""
        return self.client.read("user_limits")["user_limits"].value

    @user_limits.setter
    def user_limits(self, limits: Mapping[str, Sequence[float]]) -> None:
        self.client.write("user_limits", {axis: [float(lo), float(hi)] for axis, (lo, hi) in limits.items()})

    @property
    def positions(self) -> Dict[str, Any]:
        """Stored positions: name -> {pose, user_frame, object_frame, time}."""
        return self.client.read("positions")["positions"].value

    def save_position(self, name: str, pose: Optional[Mapping[str, float]] = None) -> str:
        """Stores the set point (or ``pose``, in the user frame) under ``name``."""
        return self.client.command("SavePosition", name if pose is None else {"name": name, "pose": dict(pose)})

    def goto_position(self, name: str, timeout: Optional[float] = None) -> MoveStatus:
        """Moves to a stored position (the same place of the platform, whatever the frames)."""
        stored = self.positions.get(name)
        target = dict(zip(AXES, stored["pose"])) if stored else {}
        status = MoveStatus(target, timeout if timeout is not None else self.timeout, self.settle_time)
        return self._start(status, "GotoPosition", name)

    def delete_position(self, name: str) -> str:
        return self.client.command("DeletePosition", name)

    def reach(self, direction: Optional[Sequence[float]] = None) -> Dict[str, Any]:
        """From the set point: {axis: [min, max]} with the other axes where they are, or
        with ``direction`` (six numbers, mm and deg) the longest step along it."""
        return self.client.command("Reach", None if direction is None else {"direction": [float(v) for v in direction]})

    # ---- fly scans and the data recorder (not ophyd's: hexapodd's, docs/fly-scans.md) ------

    def fly(self, axes: Mapping[str, Sequence[float]], intervals: int, time: float, *, output: Optional[int] = None,
            pulse_width: Optional[float] = None, timeout: Optional[float] = None,
            poll_period: Optional[float] = None) -> FlyScanResult:
        """Flies ``axes`` ({"z": [0.1, 0.6]}, several: one straight line from all
        starts to all ends) with ``intervals``+1 triggers one every ``time`` s, waits
        for the end and returns the result, one row per trigger (``result.rows``).

        A refusal (a run-up outside the workspace, a bad argument) raises HexapodError
        before anything moves. A scan stopped or failed raises FlyScanError, whose
        ``result`` keeps the triggers fired. Longer than ``timeout`` s (default: the
        device's move timeout): Stop, then HexapodTimeout. Ctrl-C (KeyboardInterrupt)
        sends Stop, waits for the platform to stop and raises again; ``fly_result()``
        then holds the rows fired."""
        arg: Dict[str, Any] = {
            "axes": {str(axis): [float(start), float(end)] for axis, (start, end) in axes.items()},
            "intervals": int(intervals),
            "time": float(time),
        }
        if output is not None:
            arg["output"] = int(output)
        if pulse_width is not None:
            arg["pulse_width"] = float(pulse_width)
        self.client.command("FlyScan", arg)
        limit = self.timeout if timeout is None else timeout
        deadline = None if limit is None else _now() + limit
        try:
            state, result = self._wait_fly(deadline, poll_period)
        except KeyboardInterrupt:
            self.client.stop()
            self._wait_fly(_now() + 60.0, poll_period)
            raise
        if state is None:
            self.client.stop()
            raise HexapodTimeout(f"the fly scan of {dict(axes)} took longer than {limit} s; Stop sent")
        if result.state != "done":
            raise FlyScanError(result, state)
        return result

    def fly_result(self) -> Optional[FlyScanResult]:
        """The running or last fly scan (None when there has been none)."""
        data = self.client.read_value("fly_scan") or {}
        return FlyScanResult.from_json(data) if data else None

    def record(self, on: Optional[bool] = None, clear: bool = False) -> Dict[str, Any]:
        """Starts (``on=True``) or stops (``on=False``) recording every estimate, and
        with ``clear`` empties the ring first; returns the recorder's status (on,
        rows, capacity, seconds, oldest, newest). A fly scan records itself."""
        arg: Dict[str, Any] = {}
        if clear:
            arg["clear"] = True
        if on is not None:
            arg["on"] = bool(on)
        if not arg:
            return self.client.read_value("recorder")
        return self.client.command("Record", arg)

    def recorded_data(self, from_: Optional[float] = None, to: Optional[float] = None,
                      every: Optional[int] = None) -> RecordedData:
        """The recorder's rows from ``from_`` to ``to`` (s, drive clock, as in
        ``FlyScanResult.recorded``; None: from the oldest, to the newest), every
        ``every``-th; all of them, in as many RecordedData requests as it takes."""
        arg: Dict[str, Any] = {}
        for key, value in (("from", from_), ("to", to)):
            if value is not None:
                arg[key] = float(value)
        if every is not None:
            arg["every"] = int(every)
        columns: List[str] = []
        units: List[str] = []
        rows: List[List[Optional[float]]] = []
        while True:
            part = self.client.command("RecordedData", arg)
            columns, units = list(part.get("columns", [])), list(part.get("units", []))
            rows.extend(part.get("rows", []))
            if part.get("next") is None:
                return RecordedData(columns, units, rows)
            arg["from"] = part["next"]

    def _wait_fly(self, deadline: Optional[float], poll_period: Optional[float]):
        """(state, FlyScanResult) once the device has left MOVING and the scan has
        ended (the line follows its approach); (None, None) after ``deadline``."""
        period = self.poll_period if poll_period is None else poll_period
        while True:
            state = self.client.state()
            if state != "MOVING":
                data = self.client.read_value("fly_scan") or {}
                if data.get("state") != "running":
                    return state, FlyScanResult.from_json(data)
            if deadline is not None and _now() > deadline:
                return None, None
            time.sleep(period)

    # ---- locks (not ophyd's: hexapodd's, docs/security.md) -----------------------------

    def lock(self) -> str:
        """Only this connection may move the hexapod until unlock() or it disconnects;
        HexapodError("LOCKED") names the holder when another has it."""
        return self.client.lock()

    def unlock(self) -> str:
        return self.client.unlock()

    def locked(self) -> "contextlib.AbstractContextManager[str]":
        """``with hexapod.locked(): RE(plan)``: the lock for the block."""
        return self.client.locked()

    # ---- internals -----------------------------------------------------------------

    def _device_name(self) -> str:
        return self.client.device or self._attribute_info().get("device", "")

    def _attribute_info(self) -> Dict[str, Any]:
        if self._info is None:
            self._info = self.client.info()
        return self._info

    def _axis_info(self, axis: str) -> Dict[str, Any]:
        """The axis' info as first read (unit, description: what does not change)."""
        for entry in self._attribute_info().get("attributes", []):
            if entry.get("name") == axis:
                return entry
        return {}

    def _present_limits(self, *axes: str) -> Dict[str, tuple]:
        """{axis: (low, high)}: the axes' limits as the device publishes them now, read at
        each call in one request (the pose, the frames, the user limits and other clients
        change them). A device that follows the pose (its info has machine_min_value)
        gives each axis' reach from the set point with the other axes where they are,
        user limits included: as it is. An older one gives its static range, narrowed
        here by the user limits. None where the device gives none."""
        infos = {entry.get("name"): entry for entry in self.client.info(*axes).get("attributes", [])}
        follows_pose = any("machine_min_value" in info for info in infos.values())
        user_limits = {} if follows_pose else self.user_limits
        limits = {}
        for axis in axes:
            info = infos.get(axis, {})
            low, high = info.get("min_value"), info.get("max_value")
            user = user_limits.get(axis)
            if user:
                low = user[0] if low is None else max(low, user[0])
                high = user[1] if high is None else min(high, user[1])
            limits[axis] = (low, high)
        return limits

    def _limits(self, axis: str) -> tuple:
        return self._present_limits(axis)[axis]

    def _moving(self) -> List[bool]:
        """Per axis (x ... psi), whether it changes along the present path: the device's
        `moving`, or every axis while the state is MOVING on a device without it."""
        if "moving" not in self._attribute_names():
            return [self.client.state() == "MOVING"] * len(AXES)
        return [bool(m) for m in self.client.read_value("moving")]

    def _attribute_names(self) -> set:
        return {entry.get("name") for entry in self._attribute_info().get("attributes", [])}

    def _move(self, target: Dict[str, float], timeout: Optional[float]) -> MoveStatus:
        return self._start(MoveStatus(target, timeout, self.settle_time), "MoveTo", target)

    def _move_axis(self, axis: str, value: float, timeout: Optional[float]) -> MoveStatus:
        """One axis as a per-axis motor moves it: a write of its attribute, so that the
        other axes set next (bluesky's ``mv(hx.x, 1, hx.y, 2)``) join the same move
        (the daemon's merge window, docs/operations.md "Six motors")."""
        status = MoveStatus({axis: value}, timeout, self.settle_time)
        self.client.write(axis, value)
        return self._watch(status)

    def _start(self, status: MoveStatus, command: str, arg: Any) -> MoveStatus:
        """Sends the command that moves (raises HexapodError when refused), then watches it."""
        reply = self.client.command(command, arg)
        if isinstance(reply, dict) and reply.get("moved") is False:  # the platform is there already
            status._finish(True, result=reply.get("message", "nothing to move"))
            return status
        return self._watch(status)

    def _watch(self, status: MoveStatus) -> MoveStatus:
        self._active = status
        threading.Thread(target=self._supervise, args=(status,), name="hexapod-move", daemon=True).start()
        return status

    def _at_target(self, target: Mapping[str, float]) -> bool:
        """Whether every axis' set point is `target`'s value as the device reads it (on its
        readings' grid: 0.1 um, 1e-6 deg)."""
        readings = self.client.read(*target.keys())
        grid = {axis: 1e-4 if _UNITS[axis] == "mm" else 1e-6 for axis in target}
        return all(abs(readings[axis].w_value - value) <= 0.5 * grid[axis] + 1e-12 for axis, value in target.items())

    def _supervise(self, status: MoveStatus) -> None:
        deadline = None if status.timeout is None else time.monotonic() + status.timeout
        seen_moving = False
        try:
            while True:
                state = self.client.state()
                if state != "MOVING":
                    break
                seen_moving = True
                if deadline is not None and time.monotonic() > deadline:
                    self.client.stop()
                    raise HexapodTimeout(f"the move to {status.target} took longer than {status.timeout} s; Stop sent")
                time.sleep(self.poll_period)
            move = self.client.read_value("move") or {}
            result = move.get("result", "") if isinstance(move, dict) else ""
            # A write that moved nothing (the axis there already) leaves the state ON and
            # the last move's result as it was: the set point then is the target.
            nothing_moved = not seen_moving and self._at_target(status.target)
            if state == "ON" and (result.startswith("move complete") or nothing_moved):
                if status.settle_time > 0:
                    time.sleep(status.settle_time)
                status._finish(True, result=result)
            else:
                status._finish(False, HexapodError("MOVE_FAILED", f"the device is {state}: {self.client.status()}"),
                               result=result)
        except HexapodError as e:
            status._finish(False, e)
        finally:
            if self._active is status:
                self._active = None


def _now() -> float:
    return time.monotonic()


class HexapodAxis:
    """One axis of a Hexapod as an ophyd-like positioner: ``set(value)``,
    ``position``, ``read()``, ``describe()``, ``stop()``, ``egu``, ``limits``,
    ``moving``. Several axes set one after the other (bluesky's ``mv(h.x, 1, h.y, 2)``)
    join one move (the device's merge window), and a set during a move retargets it."""

    def __init__(self, parent: Hexapod, axis: str):
        self.parent = parent
        self.attr_name = axis
        self.egu = _UNITS[axis]

    @property
    def name(self) -> str:
        return f"{self.parent.name}_{self.attr_name}"

    @property
    def position(self) -> float:
        return self.parent.client.read_value(self.attr_name)

    @property
    def setpoint(self) -> float:
        return self.parent.client.read(self.attr_name)[self.attr_name].w_value

    @property
    def limits(self) -> tuple:
        """(low, high) in mm or deg, read now: how far this axis can go from the set point
        with the other axes where they are (the device's reach, within the machine's range
        and the user limits). They change after each move and each frame, pivot or
        user-limit change; the static machine range is in the device's info
        (machine_min_value, machine_max_value)."""
        low, high = self.parent._limits(self.attr_name)
        return (0.0 if low is None else low, 0.0 if high is None else high)

    @property
    def moving(self) -> bool:
        """Whether this axis changes along the present path (the device's ``moving``):
        False for an axis that a move of other axes leaves where it is."""
        return self.parent._moving()[AXES.index(self.attr_name)]

    @property
    def hints(self) -> Dict[str, List[str]]:
        return {"fields": [self.name]}

    @property
    def connected(self) -> bool:
        return self.parent.connected

    def set(self, value: float, **kwargs: Any) -> MoveStatus:
        return self.parent._move_axis(self.attr_name, float(value), kwargs.get("timeout", self.parent.timeout))

    def move(self, value: float, wait: bool = True, timeout: Optional[float] = None) -> MoveStatus:
        status = self.set(value)
        if wait:
            status.wait(timeout)
        return status

    def stop(self, *, success: bool = False) -> None:
        self.parent.stop(success=success)

    def read(self) -> "OrderedDict[str, Dict[str, Any]]":
        r = self.parent.client.read(self.attr_name)[self.attr_name]
        return OrderedDict([(self.name, {"value": r.value, "timestamp": r.time})])

    def describe(self) -> "OrderedDict[str, Dict[str, Any]]":
        return OrderedDict([(self.name, self._description(self.parent._limits(self.attr_name)))])

    def read_configuration(self) -> "OrderedDict[str, Dict[str, Any]]":
        return OrderedDict()

    def describe_configuration(self) -> "OrderedDict[str, Dict[str, Any]]":
        return OrderedDict()

    def trigger(self) -> MoveStatus:
        return self.parent.trigger()

    def _description(self, limits: tuple) -> Dict[str, Any]:
        info = self.parent._axis_info(self.attr_name)
        low, high = limits
        return {
            "source": f"hexapodd://{self.parent.client.host}:{self.parent.client.port}/"
                      f"{self.parent._device_name()}/{self.attr_name}",
            "dtype": "number",
            "shape": [],
            "units": info.get("unit", self.egu),
            "precision": 7 if self.egu == "deg" else 6,
            "lower_ctrl_limit": low,
            "upper_ctrl_limit": high,
        }
