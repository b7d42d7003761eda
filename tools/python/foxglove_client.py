#!/usr/bin/env python3
"""Independent test client for the Foxglove WebSocket protocol (``foxglove.websocket.v1``).

Written from the public protocol description only (foxglove/ws-protocol ``docs/spec.md``,
"Foxglove WebSocket protocol v1"), not from any server implementation. Section names in the
comments below ("spec: ...") refer to the headings of that document.

What it does (client side of the protocol):

1. opens a WebSocket offering the subprotocol ``foxglove.websocket.v1`` (and, by default,
   its Foxglove-SDK name ``foxglove.sdk.v1``, see SDK_SUBPROTOCOL) and requires the server to
   select one of the offered names (spec: Protocol overview);
2. reads the ``serverInfo`` JSON message, which must be the first message (spec: Server Info);
3. collects ``advertise`` / ``unadvertise`` ops (spec: Advertise, Unadvertise) until every
   requested topic is advertised (or, without ``--topics``, until the first advertisement
   plus a short settle time), exit code 2 naming the missing topics on timeout;
4. sends ``subscribe`` with client-chosen subscription ids (spec: Subscribe);
5. reads binary Message Data frames (opcode 0x01: u32 LE subscription id, u64 LE log time in
   ns, payload; spec: Binary messages / Message Data) until ``--messages`` per topic or
   ``--duration`` seconds; ``status``, ``removeStatus``, Time (0x02) and the other server ops
   and opcodes are recorded or ignored;
6. sends ``unsubscribe`` (spec: Unsubscribe) -- per topic as soon as it has its N messages,
   the rest at the end -- and closes the WebSocket with a normal close (1000).

Output: one JSON object on stdout::

    {"subprotocol": "<negotiated>", "server": {...serverInfo without "op"...},
     "channels": [{"id", "topic", "encoding", "schemaName", "schemaEncoding", "schema",
                   "schema_is_valid_json", "subscribed", "unadvertised"}, ...],
     "messages": {"<topic>": [{"log_time_ns", "receive_time_s", "payload"}, ...]},
     "counts": {"<topic>": n},
     "rate_hz": {"<topic>": (n-1)/(last-first log time) or null},
     "receive_rate_hz": {"<topic>": same from the receive times or null},
     "events": {...status messages, time messages, ignored ops/opcodes, late messages...},
     "warnings": [...non-fatal spec deviations...]}

Payloads of channels with encoding ``json`` are decoded as JSON (strict: NaN/Infinity are
rejected); other payloads are base64 strings. A ``json`` payload that does not decode is kept
as base64 with an extra ``"decode_error"`` key and a warning.

Exit codes: 0 success; 1 protocol violation (subprotocol not selected, no/late serverInfo,
text frame that is not a JSON object with a string ``op``, malformed advertise/unadvertise,
empty or truncated binary frame of a known opcode, Message Data with a subscription id the
client never issued); 2 requested topics not advertised within ``--timeout``; 3 fewer than
``--messages`` per topic within ``--timeout`` when no ``--duration`` was given (the partial JSON
is still printed); 4 connection failure / connection closed by the server; 5 usage error.
Every non-zero exit writes one line to stderr.

``--self-test`` runs an in-process server implementing the server side of the spec (with
``websockets``' server) through normal and faulty scenarios and checks the client against it.

Only third-party dependency: ``websockets`` (>= 13, the ``websockets.asyncio`` API).
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import inspect
import json
import math
import os
import struct
import sys
import time
from typing import Any

try:
    from websockets.asyncio.client import connect as _ws_connect
    from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidURI
except ImportError:  # pragma: no cover - depends on the installed version
    sys.stderr.write("foxglove_client: needs the 'websockets' package (>= 13)\n")
    raise SystemExit(4)

SUBPROTOCOL = "foxglove.websocket.v1"
# Servers built on the Foxglove SDK (crate `foxglove`, foxglove_bridge >= 3) accept only this
# name for the same v1 wire protocol and answer HTTP 400 to `foxglove.websocket.v1` alone.
# Not in the spec; offered in second place so that either kind of server can be tested.
# (`foxglove.sdk.v1.1`, with a different advertise form, is deliberately not offered.)
SDK_SUBPROTOCOL = "foxglove.sdk.v1"
DEFAULT_SUBPROTOCOLS = (SUBPROTOCOL, SDK_SUBPROTOCOL)

# spec: Binary messages (server -> client opcodes; client -> server reuses 0x01/0x02 for
# Client Message Data / Service Call Request, so opcodes are direction-specific).
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02
OP_SERVICE_CALL_RESPONSE = 0x03
OP_FETCH_ASSET_RESPONSE = 0x04

EXIT_OK = 0
EXIT_VIOLATION = 1
EXIT_MISSING_TOPICS = 2
EXIT_INCOMPLETE = 3
EXIT_CONNECTION = 4
EXIT_USAGE = 5

DEFAULT_TIMEOUT_S = 10.0
DEFAULT_MESSAGES = 10  # used when neither --messages nor --duration is given
SETTLE_S = 0.3  # extra time to collect further advertise ops when subscribing to everything
MAX_FRAME_BYTES = 256 * 1024 * 1024
MAX_RECORDED_EVENTS = 200

# json ops the server may send (spec: Summary of messages / Sent by server)
KNOWN_SERVER_OPS = {
    "serverInfo", "status", "removeStatus", "advertise", "unadvertise", "parameterValues",
    "advertiseServices", "unadvertiseServices", "connectionGraphUpdate", "serviceCallFailure",
}


class ClientError(Exception):
    exit_code = EXIT_VIOLATION


class ProtocolViolation(ClientError):
    exit_code = EXIT_VIOLATION


class MissingTopics(ClientError):
    exit_code = EXIT_MISSING_TOPICS

    def __init__(self, missing: list[str], advertised: list[str], timeout: float):
        self.missing = missing
        self.advertised = advertised
        super().__init__(
            f"timeout after {timeout:g} s: topics not advertised: {', '.join(missing)}"
            f" (advertised: {', '.join(advertised) if advertised else 'none'})")


class IncompleteMessages(ClientError):
    exit_code = EXIT_INCOMPLETE

    def __init__(self, message: str, result: dict):
        self.result = result
        super().__init__(message)


class ConnectionFailure(ClientError):
    exit_code = EXIT_CONNECTION


# ---------------------------------------------------------------------------------------------
# pure frame decoding


def _reject_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


def strict_json_loads(text: str) -> Any:
    """json.loads that rejects NaN / Infinity (not JSON per RFC 8259)."""
    return json.loads(text, parse_constant=_reject_constant)


def parse_text_frame(text: str) -> dict:
    """spec: JSON messages -- each text message is a JSON object with a string field ``op``."""
    try:
        obj = strict_json_loads(text)
    except ValueError as exc:
        raise ProtocolViolation(f"text frame is not valid JSON ({exc}): {_excerpt(text)}")
    if not isinstance(obj, dict):
        raise ProtocolViolation(f"text frame is not a JSON object: {_excerpt(text)}")
    op = obj.get("op")
    if not isinstance(op, str):
        raise ProtocolViolation(f"text frame has no string 'op' field: {_excerpt(text)}")
    return obj


def parse_binary_frame(data: bytes) -> tuple:
    """Decode a server->client binary frame (spec: Binary messages; integers little-endian).

    Returns ("messageData", sub_id, log_time_ns, payload) | ("time", ns) |
    ("serviceCallResponse", service_id, call_id, encoding, payload) |
    ("fetchAssetResponse", request_id, status, error, data) | ("unknown", opcode, rest).
    Raises ProtocolViolation on framing errors.
    """
    if len(data) == 0:
        raise ProtocolViolation("empty binary frame (no opcode byte)")
    opcode = data[0]
    if opcode == OP_MESSAGE_DATA:
        if len(data) < 13:
            raise ProtocolViolation(
                f"truncated messageData frame: {len(data)} bytes, need >= 13 (1+4+8)")
        sub_id, log_time = struct.unpack_from("<IQ", data, 1)
        return ("messageData", sub_id, log_time, bytes(data[13:]))
    if opcode == OP_TIME:
        if len(data) < 9:
            raise ProtocolViolation(f"truncated time frame: {len(data)} bytes, need 9 (1+8)")
        (ts,) = struct.unpack_from("<Q", data, 1)
        return ("time", ts, len(data) - 9)
    if opcode == OP_SERVICE_CALL_RESPONSE:
        if len(data) < 13:
            raise ProtocolViolation(f"truncated serviceCallResponse frame: {len(data)} bytes")
        service_id, call_id, enc_len = struct.unpack_from("<III", data, 1)
        if 13 + enc_len > len(data):
            raise ProtocolViolation("serviceCallResponse encoding length exceeds frame")
        encoding = bytes(data[13:13 + enc_len]).decode("utf-8", errors="replace")
        return ("serviceCallResponse", service_id, call_id, encoding, bytes(data[13 + enc_len:]))
    if opcode == OP_FETCH_ASSET_RESPONSE:
        if len(data) < 10:
            raise ProtocolViolation(f"truncated fetchAssetResponse frame: {len(data)} bytes")
        request_id, status, err_len = struct.unpack_from("<IBI", data, 1)
        if 10 + err_len > len(data):
            raise ProtocolViolation("fetchAssetResponse error length exceeds frame")
        err = bytes(data[10:10 + err_len]).decode("utf-8", errors="replace")
        return ("fetchAssetResponse", request_id, status, err, bytes(data[10 + err_len:]))
    return ("unknown", opcode, bytes(data[1:]))


def _excerpt(value: Any, limit: int = 80) -> str:
    text = value if isinstance(value, str) else repr(value)
    text = text.replace("\n", "\\n").replace("\r", "\\r")
    return text if len(text) <= limit else text[:limit] + "..."


def _is_uint(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def schema_is_valid_json(schema: Any) -> bool:
    if not isinstance(schema, str):
        return False
    try:
        strict_json_loads(schema)
    except ValueError:
        return False
    return True


def _rate(times: list, per_second: float = 1.0) -> float | None:
    """(n - 1) / (last - first); ``per_second`` is the number of time units in one second."""
    if len(times) < 2:
        return None
    span = max(times) - min(times)  # exact for integer nanoseconds
    if span <= 0:
        return None
    return (len(times) - 1) * per_second / span


# ---------------------------------------------------------------------------------------------
# client


class FoxgloveClient:
    """One client session. ``await run()`` returns the result dict or raises ClientError."""

    def __init__(self, url: str, topics: list[str] | None = None, messages: int | None = None,
                 duration: float | None = None, timeout: float = DEFAULT_TIMEOUT_S,
                 settle: float = SETTLE_S, subprotocols=DEFAULT_SUBPROTOCOLS):
        self.url = url
        self.subprotocols = list(subprotocols)
        self.subprotocol: str | None = None
        self.requested = list(dict.fromkeys(topics)) if topics else None
        if messages is None and duration is None:
            messages = DEFAULT_MESSAGES
        self.n_messages = messages
        self.duration = duration
        self.timeout = timeout
        self.settle = settle

        self.ws = None
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}  # currently advertised, by channel id
        self.channel_records: dict[int, dict] = {}  # every channel seen (latest advertisement)
        self.advertise_ops = 0
        self.active_subs: dict[int, int] = {}  # subscription id -> channel id
        self.sub_topic: dict[int, str] = {}  # every issued subscription id -> topic
        self.channels_changed = False  # an advertise/unadvertise arrived since the last subscribe
        self.subscribed_channels: set[int] = set()
        self.next_sub_id = 1
        self.targets: set[str] = set(self.requested or [])
        self.completed: set[str] = set()
        self.messages: dict[str, list[dict]] = {}
        self.warnings: list[str] = []
        self.events: dict[str, Any] = {
            "status": [], "status_count": 0, "removed_status_ids": [],
            "time_count": 0, "last_time_ns": None,
            "unadvertised_channel_ids": [], "resubscribed_topics": [],
            "late_messages": 0, "ignored_ops": {}, "ignored_opcodes": {},
            "subscribe_ops": 0, "unsubscribe_ops": 0, "server_info_count": 0,
        }

    # -- helpers -------------------------------------------------------------------------------

    def _warn(self, text: str) -> None:
        if len(self.warnings) < MAX_RECORDED_EVENTS:
            self.warnings.append(text)

    def _bump(self, key: str, name: str) -> None:
        table = self.events[key]
        table[name] = table.get(name, 0) + 1

    async def _send_json(self, obj: dict) -> None:
        await self.ws.send(json.dumps(obj, separators=(",", ":")))

    async def _recv(self, deadline: float):
        """Next frame, or None when the deadline passed."""
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return None
        try:
            return await asyncio.wait_for(self.ws.recv(), timeout=remaining)
        except asyncio.TimeoutError:
            return None
        except ConnectionClosed as exc:
            raise ConnectionFailure(f"connection closed by server: {_close_text(exc)}")

    # -- frame handling ------------------------------------------------------------------------

    def handle_frame(self, frame, receive_time: float) -> None:
        if isinstance(frame, str):
            self._handle_json(parse_text_frame(frame))
        else:
            self._handle_binary(parse_binary_frame(frame), receive_time)

    def _handle_json(self, msg: dict) -> None:
        op = msg["op"]
        if self.server_info is None and op != "serverInfo":
            # spec: Protocol overview / Server Info -- sent upon connection, before anything else
            raise ProtocolViolation(f"first message is op '{op}', expected 'serverInfo'")
        if op == "serverInfo":
            self._on_server_info(msg)
        elif op == "advertise":
            self._on_advertise(msg)
        elif op == "unadvertise":
            self._on_unadvertise(msg)
        elif op == "status":
            self._on_status(msg)
        elif op == "removeStatus":
            ids = msg.get("statusIds")
            if not isinstance(ids, list) or not ids:
                self._warn("removeStatus without a non-empty 'statusIds' array")
            else:
                self.events["removed_status_ids"].extend(ids[:MAX_RECORDED_EVENTS])
        else:
            # parameterValues, advertiseServices, connectionGraphUpdate, ... or a future op
            self._bump("ignored_ops", op)
            if op not in KNOWN_SERVER_OPS:
                self._warn(f"unknown op '{op}' ignored")

    def _on_server_info(self, msg: dict) -> None:
        self.events["server_info_count"] += 1
        if self.server_info is not None:
            self._warn("serverInfo received more than once; keeping the latest")
        name = msg.get("name")
        caps = msg.get("capabilities")
        if not isinstance(name, str):
            raise ProtocolViolation("serverInfo 'name' is missing or not a string")
        if not isinstance(caps, list) or not all(isinstance(c, str) for c in caps):
            raise ProtocolViolation("serverInfo 'capabilities' is missing or not a string array")
        encodings = msg.get("supportedEncodings")
        if encodings is not None and (not isinstance(encodings, list)
                                      or not all(isinstance(e, str) for e in encodings)):
            self._warn("serverInfo 'supportedEncodings' is not a string array")
        self.server_info = {k: v for k, v in msg.items() if k != "op"}

    def _on_advertise(self, msg: dict) -> None:
        channels = msg.get("channels")
        if not isinstance(channels, list):
            raise ProtocolViolation("advertise without a 'channels' array")
        self.advertise_ops += 1
        self.channels_changed = True
        for ch in channels:
            if not isinstance(ch, dict):
                raise ProtocolViolation(f"advertise channel is not an object: {_excerpt(ch)}")
            if not _is_uint(ch.get("id")):
                raise ProtocolViolation(
                    f"advertise channel without an integer 'id': {_excerpt(ch)}")
            for field in ("topic", "encoding", "schemaName"):
                if not isinstance(ch.get(field), str):
                    raise ProtocolViolation(
                        f"advertise channel {ch['id']} has no string '{field}'")
            if "schema" not in ch:
                self._warn(f"advertise channel {ch['id']} ({ch['topic']}) has no 'schema'")
            elif not isinstance(ch["schema"], str):
                raise ProtocolViolation(f"advertise channel {ch['id']} 'schema' is not a string")
            if ch.get("schemaEncoding") is not None and not isinstance(ch["schemaEncoding"], str):
                raise ProtocolViolation(
                    f"advertise channel {ch['id']} 'schemaEncoding' is not a string")
            cid = ch["id"]
            old = self.channels.get(cid)
            if old is not None and any(old.get(k) != ch.get(k) for k in
                                       ("topic", "encoding", "schemaName", "schema")):
                # spec: Advertise -- ids are only reused for the exact same channel
                self._warn(f"channel id {cid} re-advertised with different topic/encoding/schema")
            self.channels[cid] = ch
            self.channel_records[cid] = {
                "id": cid,
                "topic": ch["topic"],
                "encoding": ch["encoding"],
                "schemaName": ch["schemaName"],
                "schemaEncoding": ch.get("schemaEncoding"),
                "schema": ch.get("schema"),
                "schema_is_valid_json": schema_is_valid_json(ch.get("schema")),
                "subscribed": self.channel_records.get(cid, {}).get("subscribed", False),
                "unadvertised": False,
            }

    def _on_unadvertise(self, msg: dict) -> None:
        ids = msg.get("channelIds")
        if not isinstance(ids, list) or not all(_is_uint(i) for i in ids):
            raise ProtocolViolation("unadvertise without an integer 'channelIds' array")
        self.channels_changed = True
        for cid in ids:
            self.events["unadvertised_channel_ids"].append(cid)
            if cid not in self.channels:
                self._warn(f"unadvertise of unknown channel id {cid}")
                continue
            del self.channels[cid]
            self.channel_records[cid]["unadvertised"] = True
            self.subscribed_channels.discard(cid)
            for sid, sub_cid in list(self.active_subs.items()):
                if sub_cid == cid:  # the subscription ends with the channel
                    del self.active_subs[sid]

    def _on_status(self, msg: dict) -> None:
        self.events["status_count"] += 1
        level, text = msg.get("level"), msg.get("message")
        if level not in (0, 1, 2) or isinstance(level, bool) or not isinstance(text, str):
            self._warn(f"malformed status message: {_excerpt(json.dumps(msg))}")
        if len(self.events["status"]) < MAX_RECORDED_EVENTS:
            entry = {"level": level, "message": text}
            if "id" in msg:
                entry["id"] = msg["id"]
            self.events["status"].append(entry)

    def _handle_binary(self, frame: tuple, receive_time: float) -> None:
        if self.server_info is None:
            raise ProtocolViolation("binary frame received before serverInfo")
        kind = frame[0]
        if kind == "messageData":
            _, sid, log_time, payload = frame
            self._on_message_data(sid, log_time, payload, receive_time)
        elif kind == "time":
            self.events["time_count"] += 1
            self.events["last_time_ns"] = frame[1]
            if frame[2]:
                self._warn(f"time frame has {frame[2]} trailing bytes")
            if "time" not in self.server_info.get("capabilities", []):
                self._warn("time message without the 'time' capability")
        elif kind == "unknown":
            self._bump("ignored_opcodes", f"0x{frame[1]:02x}")
        else:  # service call / fetch asset responses: never requested by this client
            self._bump("ignored_opcodes", kind)
            self._warn(f"unsolicited {kind} frame ignored")

    def _on_message_data(self, sid: int, log_time: int, payload: bytes, receive_time: float):
        # spec: Message Data -- "Subscription id must correspond to a Subscribe that was
        # previously sent."
        if sid not in self.sub_topic:
            raise ProtocolViolation(f"messageData with unknown subscription id {sid}")
        if sid not in self.active_subs:
            # sent before the server processed our unsubscribe (or the unadvertise): allowed race
            self.events["late_messages"] += 1
            return
        cid = self.active_subs[sid]
        topic = self.channels[cid]["topic"]
        if self.n_messages is not None and len(self.messages.get(topic, [])) >= self.n_messages:
            self.events["late_messages"] += 1
            return
        entry: dict[str, Any] = {"log_time_ns": log_time, "receive_time_s": receive_time}
        if self.channels[cid]["encoding"] == "json":
            try:
                entry["payload"] = strict_json_loads(payload.decode("utf-8"))
            except (UnicodeDecodeError, ValueError) as exc:
                entry["payload"] = base64.b64encode(payload).decode("ascii")
                entry["decode_error"] = str(exc)
                self._warn(f"{topic}: json payload does not decode: {exc}")
        else:
            entry["payload"] = base64.b64encode(payload).decode("ascii")
        self.messages.setdefault(topic, []).append(entry)

    # -- subscription management ---------------------------------------------------------------

    async def _subscribe_targets(self) -> None:
        """Subscribe to every advertised, not yet subscribed channel of an unfinished target."""
        self.channels_changed = False
        subs = []
        for cid, ch in sorted(self.channels.items()):
            topic = ch["topic"]
            if self.requested is None:
                self.targets.add(topic)
            if topic not in self.targets or topic in self.completed:
                continue
            if cid in self.subscribed_channels:  # spec: one subscription per channel
                continue
            sid = self.next_sub_id
            self.next_sub_id += 1
            if topic in self.sub_topic.values():
                self.events["resubscribed_topics"].append(topic)
            self.active_subs[sid] = cid
            self.sub_topic[sid] = topic
            self.subscribed_channels.add(cid)
            self.channel_records[cid]["subscribed"] = True
            subs.append({"id": sid, "channelId": cid})
        if subs:
            self.events["subscribe_ops"] += 1
            await self._send_json({"op": "subscribe", "subscriptions": subs})

    async def _unsubscribe(self, sids: list[int]) -> None:
        sids = [s for s in sids if s in self.active_subs]
        if not sids:
            return
        for sid in sids:
            self.subscribed_channels.discard(self.active_subs.pop(sid))
        self.events["unsubscribe_ops"] += 1
        await self._send_json({"op": "unsubscribe", "subscriptionIds": sids})

    async def _retire_completed(self) -> None:
        if self.n_messages is None:
            return
        done = [t for t in self.targets - self.completed
                if len(self.messages.get(t, [])) >= self.n_messages]
        if not done:
            return
        self.completed.update(done)
        await self._unsubscribe([sid for sid, cid in self.active_subs.items()
                                 if self.channels[cid]["topic"] in done])

    # -- phases --------------------------------------------------------------------------------

    def _advertised_topics(self) -> list[str]:
        return sorted({ch["topic"] for ch in self.channels.values()})

    async def _wait_for_channels(self, deadline: float) -> None:
        settle_until = None
        while True:
            topics = set(self._advertised_topics())
            if self.requested is not None:
                if all(t in topics for t in self.requested):
                    return
            elif self.advertise_ops and settle_until is None:
                # spec: Advertise -- at least one advertise is sent upon connection; wait a
                # little for further ones before subscribing to everything
                settle_until = min(deadline, time.monotonic() + self.settle)
            if settle_until is not None and time.monotonic() >= settle_until:
                return
            frame = await self._recv(settle_until if settle_until is not None else deadline)
            if frame is None:
                if settle_until is not None:
                    return
                missing = ([t for t in self.requested if t not in topics]
                           if self.requested is not None else ["<any topic>"])
                raise MissingTopics(missing, sorted(topics), self.timeout)
            self.handle_frame(frame, time.time())

    async def run(self) -> dict:
        start = time.monotonic()
        deadline = start + self.timeout
        kwargs: dict[str, Any] = {
            "subprotocols": self.subprotocols, "max_size": MAX_FRAME_BYTES,
            "open_timeout": self.timeout, "close_timeout": 2,
        }
        if "proxy" in inspect.signature(_ws_connect.__init__).parameters:
            kwargs["proxy"] = None  # never route the test connection through an HTTP proxy
        try:
            self.ws = await _ws_connect(self.url, **kwargs)
        except (OSError, asyncio.TimeoutError, InvalidHandshake, InvalidURI) as exc:
            raise ConnectionFailure(f"cannot connect to {self.url}: {exc or type(exc).__name__}")
        try:
            # spec: Protocol overview -- the server must select a compatible subprotocol
            self.subprotocol = self.ws.subprotocol
            if self.subprotocol not in self.subprotocols:
                raise ProtocolViolation(
                    f"server selected subprotocol {self.subprotocol!r}, expected one of "
                    f"{', '.join(self.subprotocols)}")
            frame = await self._recv(deadline)
            if frame is None:
                raise ProtocolViolation(f"no serverInfo within {self.timeout:g} s")
            if not isinstance(frame, str):
                raise ProtocolViolation("first message is a binary frame, expected serverInfo")
            self.handle_frame(frame, time.time())

            await self._wait_for_channels(deadline)
            await self._subscribe_targets()

            t0 = time.monotonic()
            recv_deadline = t0 + (self.duration if self.duration is not None else self.timeout)
            while True:
                if self.n_messages is not None and self.targets and self.targets <= self.completed:
                    break
                frame = await self._recv(recv_deadline)
                if frame is None:
                    break
                self.handle_frame(frame, time.time())
                await self._retire_completed()
                if self.channels_changed:  # re-advertised / newly advertised channels
                    await self._subscribe_targets()

            await self._unsubscribe(list(self.active_subs))
        finally:
            try:
                await self.ws.close()
            except Exception:  # closing is best effort
                pass

        result = self.result()
        if self.n_messages is not None and self.duration is None:
            short = {t: result["counts"].get(t, 0) for t in sorted(self.targets)
                     if result["counts"].get(t, 0) < self.n_messages}
            if short:
                detail = ", ".join(f"{t} {n}/{self.n_messages}" for t, n in short.items())
                raise IncompleteMessages(
                    f"timeout after {self.timeout:g} s: too few messages: {detail}", result)
        return result

    def result(self) -> dict:
        topics = sorted(self.targets)
        msgs = {t: self.messages.get(t, []) for t in topics}
        return {
            "subprotocol": self.subprotocol,
            "server": self.server_info,
            "channels": [self.channel_records[c] for c in sorted(self.channel_records)],
            "messages": msgs,
            "counts": {t: len(m) for t, m in msgs.items()},
            "rate_hz": {t: _rate([e["log_time_ns"] for e in m], 1e9) for t, m in msgs.items()},
            "receive_rate_hz": {t: _rate([e["receive_time_s"] for e in m])
                                for t, m in msgs.items()},
            "events": self.events,
            "warnings": self.warnings,
        }


def _close_text(exc: ConnectionClosed) -> str:
    rcvd = getattr(exc, "rcvd", None)
    if rcvd is not None:
        return f"code {rcvd.code} {rcvd.reason!r}".strip()
    return str(exc) or "no close frame"


# ---------------------------------------------------------------------------------------------
# self-test: a small server implementing the server side of the spec

_BASE_LOG_NS = 1_700_000_000_000_000_000
_PERIOD_NS = 5_000_000  # 200 Hz
_SCHEMA_A = '{"type":"object","properties":{"topic":{"type":"string"},"seq":{"type":"integer"}}}'


class _SelfTestServer:
    """Server side of foxglove.websocket.v1; the scenario is taken from the request path."""

    def __init__(self):
        self.conns: list[dict] = []

    def _channels(self, scenario: str) -> list[dict]:
        a = {"id": 1, "topic": "/a", "encoding": "json", "schemaName": "A",
             "schema": _SCHEMA_A, "schemaEncoding": "jsonschema"}
        b = {"id": 2, "topic": "/b", "encoding": "json", "schemaName": "B",
             "schema": '{"type":"object"}', "schemaEncoding": "jsonschema"}
        if scenario in ("readvertise", "never"):
            return [a]
        return [a, b]

    async def handler(self, ws) -> None:
        scenario = ws.request.path.strip("/") or "normal"
        conn = {"scenario": scenario, "subscribe": [], "unsubscribe": [], "errors": [],
                "closed_cleanly": False}
        self.conns.append(conn)
        chans = {c["id"]: c for c in self._channels(scenario)}
        active: dict[int, int] = {}  # sub id -> channel id
        tasks: dict[int, asyncio.Task] = {}

        async def send_json(obj):
            await ws.send(json.dumps(obj))

        async def sender(sid: int, cid: int):
            try:
                await _send_loop(sid, cid)
            except ConnectionClosed:
                pass

        async def _send_loop(sid: int, cid: int):
            seq = 0
            while True:
                ch = chans.get(cid)
                if ch is None:
                    return
                if ch["encoding"] == "json":
                    payload = json.dumps({"topic": ch["topic"], "seq": seq}).encode()
                else:
                    payload = bytes([seq & 0xFF, 0xFE, 0x00, 0x80])
                await ws.send(struct.pack("<BIQ", OP_MESSAGE_DATA, sid,
                                          _BASE_LOG_NS + seq * _PERIOD_NS) + payload)
                seq += 1
                if scenario == "readvertise" and cid == 1 and seq == 3:
                    # channel goes away and comes back with a new id (spec: Advertise/Unadvertise)
                    del chans[1]
                    await send_json({"op": "unadvertise", "channelIds": [1]})
                    new = dict(self._channels(scenario)[0], id=7)
                    chans[7] = new
                    await send_json({"op": "advertise", "channels": [new]})
                    return
                await asyncio.sleep(_PERIOD_NS / 1e9)

        try:
            if scenario == "no_server_info":
                await send_json({"op": "advertise", "channels": list(chans.values())})
            else:
                info = {"op": "serverInfo", "name": "foxglove-client-selftest",
                        "capabilities": ["time"], "metadata": {"k": "v"},
                        "sessionId": "selftest-1"}
                if scenario == "bad_server_info":
                    del info["capabilities"]
                await send_json(info)
            if scenario == "bad_advertise":
                await send_json({"op": "advertise", "channels": [{"id": 1, "encoding": "json"}]})
            else:
                await send_json({"op": "advertise", "channels": list(chans.values())})
            if scenario == "normal":
                await send_json({"op": "status", "level": 0, "message": "hello", "id": "s1"})
                await ws.send(struct.pack("<BQ", OP_TIME, _BASE_LOG_NS))
                await send_json({"op": "someFutureOp", "x": 1})
                await ws.send(bytes([0x7F, 1, 2, 3]))
                await send_json({"op": "removeStatus", "statusIds": ["s1"]})
                c = {"id": 3, "topic": "/c", "encoding": "protobuf", "schemaName": "pkg.C",
                     "schema": base64.b64encode(b"\x0a\x03abc").decode()}
                chans[3] = c
                await send_json({"op": "advertise", "channels": [c]})
            elif scenario == "bad_text":
                await ws.send("this is not json")
            elif scenario == "text_no_op":
                await ws.send('{"foo": 1}')
            elif scenario == "text_array":
                await ws.send("[1, 2, 3]")
            elif scenario == "empty_binary":
                await ws.send(b"")

            async for raw in ws:
                if isinstance(raw, bytes):
                    conn["errors"].append("client sent a binary frame")
                    continue
                try:
                    msg = json.loads(raw)
                    op = msg["op"]
                except (ValueError, KeyError, TypeError):
                    conn["errors"].append(f"bad client text frame {raw!r}")
                    continue
                if op == "subscribe":
                    conn["subscribe"].append(msg["subscriptions"])
                    for s in msg["subscriptions"]:
                        sid, cid = s.get("id"), s.get("channelId")
                        if not _is_uint(sid) or sid in active:
                            conn["errors"].append(f"bad/reused subscription id {sid}")
                            await send_json({"op": "status", "level": 2,
                                             "message": f"bad subscription id {sid}"})
                            continue
                        if cid not in chans or cid in active.values():
                            conn["errors"].append(f"bad channel id {cid}")
                            continue
                        active[sid] = cid
                        if scenario == "unknown_sub":
                            await ws.send(struct.pack("<BIQ", 1, sid + 1000, 0) + b"{}")
                        elif scenario == "short_frame":
                            await ws.send(b"\x01\x01\x00")
                        else:
                            tasks[sid] = asyncio.create_task(sender(sid, cid))
                elif op == "unsubscribe":
                    conn["unsubscribe"].append(msg["subscriptionIds"])
                    for sid in msg["subscriptionIds"]:
                        if sid not in active:
                            conn["errors"].append(f"unsubscribe of unknown id {sid}")
                            continue
                        task = tasks.pop(sid, None)
                        if task:
                            task.cancel()
                        cid = active.pop(sid)
                        if scenario == "normal" and cid in chans:
                            # a message "already in flight" when the unsubscribe arrived
                            await ws.send(struct.pack("<BIQ", 1, sid, 0) + b'{"late":true}')
                else:
                    conn["errors"].append(f"unexpected client op {op}")
        except ConnectionClosed:
            pass  # e.g. the client closed while a late message was being sent
        finally:
            conn["closed_cleanly"] = ws.close_code == 1000  # close code received from client
            for task in tasks.values():
                task.cancel()


class _SelfTestFailure(Exception):
    pass


def _check(cond: bool, text: str) -> None:
    if not cond:
        raise _SelfTestFailure(text)


async def _self_test() -> int:
    from websockets.asyncio.server import serve

    srv = _SelfTestServer()
    cases: list[tuple[str, Any]] = []

    async with serve(srv.handler, "127.0.0.1", 0, subprotocols=[SUBPROTOCOL],
                     compression=None) as server, \
            serve(srv.handler, "127.0.0.1", 0) as plain_server, \
            serve(srv.handler, "127.0.0.1", 0, subprotocols=[SDK_SUBPROTOCOL]) as sdk_server:
        port = server.sockets[0].getsockname()[1]
        plain_port = plain_server.sockets[0].getsockname()[1]
        sdk_port = sdk_server.sockets[0].getsockname()[1]
        base = f"ws://127.0.0.1:{port}"

        async def run(path, **kw):
            kw.setdefault("timeout", 3.0)
            client = FoxgloveClient(f"{base}/{path}", **kw)
            return await client.run(), srv.conns[-1]

        async def case_normal():
            res, conn = await run("normal", topics=["/a", "/b"], messages=5)
            _check(res["subprotocol"] == SUBPROTOCOL, f"subprotocol {res['subprotocol']}")
            _check(res["server"]["name"] == "foxglove-client-selftest", "server name")
            _check(res["server"]["capabilities"] == ["time"], "capabilities")
            _check(res["server"]["sessionId"] == "selftest-1", "sessionId kept")
            _check("op" not in res["server"], "op stripped from server")
            _check(res["counts"] == {"/a": 5, "/b": 5}, f"counts {res['counts']}")
            for t in ("/a", "/b"):
                seqs = [m["payload"] for m in res["messages"][t]]
                _check(seqs == [{"topic": t, "seq": i} for i in range(5)], f"{t} payloads {seqs}")
                logs = [m["log_time_ns"] for m in res["messages"][t]]
                _check(logs == [_BASE_LOG_NS + i * _PERIOD_NS for i in range(5)], f"{t} log times")
                _check(abs(res["rate_hz"][t] - 200.0) < 1e-6, f"{t} rate {res['rate_hz'][t]}")
                _check(all(isinstance(m["receive_time_s"], float) for m in res["messages"][t]),
                       "receive_time_s float")
            chans = {c["topic"]: c for c in res["channels"]}
            _check(set(chans) == {"/a", "/b", "/c"}, f"channels {set(chans)}")
            _check(chans["/a"]["schema_is_valid_json"] and chans["/b"]["schema_is_valid_json"],
                   "json schemas valid")
            _check(not chans["/c"]["schema_is_valid_json"], "/c schema is not json")
            _check(chans["/a"]["schemaEncoding"] == "jsonschema", "schemaEncoding")
            _check(chans["/c"]["schemaEncoding"] is None, "absent schemaEncoding -> null")
            _check(not chans["/c"]["subscribed"], "/c not subscribed")
            ev = res["events"]
            _check(ev["status"] == [{"level": 0, "message": "hello", "id": "s1"}], "status kept")
            _check(ev["removed_status_ids"] == ["s1"], "removeStatus kept")
            _check(ev["time_count"] == 1 and ev["last_time_ns"] == _BASE_LOG_NS, "time frame")
            _check(ev["ignored_ops"] == {"someFutureOp": 1}, f"ignored ops {ev['ignored_ops']}")
            _check(ev["ignored_opcodes"] == {"0x7f": 1}, "ignored opcode")
            _check(conn["errors"] == [], f"server-side errors {conn['errors']}")
            subs = [s for op in conn["subscribe"] for s in op]
            _check(sorted(s["channelId"] for s in subs) == [1, 2], f"subscribed {subs}")
            _check(len({s["id"] for s in subs}) == 2, "distinct subscription ids")
            unsubs = sorted(i for op in conn["unsubscribe"] for i in op)
            _check(unsubs == sorted(s["id"] for s in subs), f"unsubscribed {unsubs}")
            await asyncio.sleep(0.1)
            _check(conn["closed_cleanly"], "client closed with code 1000")
            return res["counts"]

        async def case_all_topics():
            res, conn = await run("normal", messages=3)
            _check(sorted(res["counts"]) == ["/a", "/b", "/c"], f"topics {res['counts']}")
            _check(all(n == 3 for n in res["counts"].values()), f"counts {res['counts']}")
            c0 = base64.b64decode(res["messages"]["/c"][0]["payload"])
            _check(c0 == bytes([0, 0xFE, 0, 0x80]), f"/c payload {c0!r}")
            _check(conn["errors"] == [], f"server-side errors {conn['errors']}")
            return res["counts"]

        async def case_duration():
            res, _ = await run("normal", topics=["/a"], duration=0.4)
            n = res["counts"]["/a"]
            _check(n >= 5, f"duration mode received {n}")
            _check(list(res["counts"]) == ["/a"], "only /a")
            return res["counts"]

        async def case_readvertise():
            res, conn = await run("readvertise", topics=["/a"], messages=6)
            _check(res["counts"] == {"/a": 6}, f"counts {res['counts']}")
            seqs = [m["payload"]["seq"] for m in res["messages"]["/a"]]
            _check(seqs == [0, 1, 2, 0, 1, 2], f"seqs {seqs}")
            _check(res["events"]["unadvertised_channel_ids"] == [1], "unadvertise recorded")
            _check(res["events"]["resubscribed_topics"] == ["/a"], "resubscribed")
            cids = [s["channelId"] for op in conn["subscribe"] for s in op]
            _check(cids == [1, 7], f"subscribed channel ids {cids}")
            _check(conn["errors"] == [], f"server-side errors {conn['errors']}")
            return res["counts"]

        async def case_sdk_name():
            client = FoxgloveClient(f"ws://127.0.0.1:{sdk_port}/normal", topics=["/a"],
                                    messages=2, timeout=3.0)
            res = await client.run()
            _check(res["subprotocol"] == SDK_SUBPROTOCOL, f"subprotocol {res['subprotocol']}")
            _check(res["counts"] == {"/a": 2}, f"counts {res['counts']}")
            try:  # offering only the spec name to an SDK-only server: handshake is refused
                await FoxgloveClient(f"ws://127.0.0.1:{sdk_port}/normal", topics=["/a"],
                                     timeout=3.0, subprotocols=[SUBPROTOCOL]).run()
            except ClientError as exc:
                return f"{SDK_SUBPROTOCOL} ok; spec-name-only -> {type(exc).__name__}"
            raise _SelfTestFailure("spec-name-only client was accepted by an SDK-only server")

        async def case_missing():
            try:
                await run("never", topics=["/a", "/nope"], timeout=0.5)
            except MissingTopics as exc:
                _check(exc.missing == ["/nope"], f"missing {exc.missing}")
                _check(exc.exit_code == 2, "exit code 2")
                return str(exc)
            raise _SelfTestFailure("no MissingTopics")

        async def expect_violation(path, needle, url=None, **kw):
            kw.setdefault("topics", ["/a"])
            kw.setdefault("messages", 3)
            try:
                if url:
                    await FoxgloveClient(url, timeout=3.0, **kw).run()
                else:
                    await run(path, **kw)
            except ProtocolViolation as exc:
                _check(needle in str(exc), f"{path}: message {exc!s} lacks {needle!r}")
                return str(exc)
            raise _SelfTestFailure(f"{path}: no ProtocolViolation")

        async def case_cli():
            proc = await asyncio.create_subprocess_exec(
                sys.executable, os.path.abspath(__file__), "--url", f"{base}/normal",
                "--topics", "/a,/b", "--messages", "4", "--timeout", "5",
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
            out, err = await proc.communicate()
            _check(proc.returncode == 0, f"cli rc {proc.returncode} stderr {err!r}")
            _check(out.count(b"\n") == 1, "one JSON line on stdout")
            res = json.loads(out)
            _check(res["counts"] == {"/a": 4, "/b": 4}, f"cli counts {res['counts']}")
            for path, args, rc, needle in (
                    ("never", ["--topics", "/a,/nope", "--timeout", "0.5"], 2, b"/nope"),
                    ("bad_text", ["--topics", "/a"], 1, b"not valid JSON"),
                    ("unknown_sub", ["--topics", "/a"], 1, b"unknown subscription id")):
                proc = await asyncio.create_subprocess_exec(
                    sys.executable, os.path.abspath(__file__), "--url", f"{base}/{path}", *args,
                    stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
                out, err = await proc.communicate()
                _check(proc.returncode == rc, f"cli {path} rc {proc.returncode} (want {rc})")
                _check(err.count(b"\n") == 1 and needle in err, f"cli {path} stderr {err!r}")
                _check(out == b"", f"cli {path} stdout not empty")
            return "exit codes 0/2/1/1"

        cases = [
            ("two json topics, 5 msgs each", case_normal),
            ("all topics (no --topics)", case_all_topics),
            ("--duration mode", case_duration),
            ("unadvertise + re-advertise -> resubscribe", case_readvertise),
            ("server accepting only foxglove.sdk.v1", case_sdk_name),
            ("missing topic -> exit 2", case_missing),
            ("non-JSON text frame", lambda: expect_violation("bad_text", "not valid JSON")),
            ("text frame without op", lambda: expect_violation("text_no_op", "'op'")),
            ("text frame not an object", lambda: expect_violation("text_array", "not a JSON object")),
            ("empty binary frame", lambda: expect_violation("empty_binary", "empty binary")),
            ("truncated messageData", lambda: expect_violation("short_frame", "truncated messageData")),
            ("unknown subscription id", lambda: expect_violation("unknown_sub", "unknown subscription id")),
            ("advertise before serverInfo", lambda: expect_violation("no_server_info", "expected 'serverInfo'")),
            ("serverInfo without capabilities", lambda: expect_violation("bad_server_info", "capabilities")),
            ("advertise channel without topic", lambda: expect_violation("bad_advertise", "'topic'")),
            ("subprotocol not selected", lambda: expect_violation(
                "no_subprotocol", "subprotocol", url=f"ws://127.0.0.1:{plain_port}/normal")),
            ("CLI: stdout JSON and exit codes", case_cli),
        ]
        failed = 0
        for name, fn in cases:
            try:
                detail = await fn()
                sys.stderr.write(f"ok   {name}: {detail}\n")
            except Exception as exc:  # noqa: BLE001 - report every failure as a failed case
                failed += 1
                sys.stderr.write(f"FAIL {name}: {type(exc).__name__}: {exc}\n")
    if failed:
        print(f"self-test FAILED: {failed} of {len(cases)} cases")
        return 1
    print(f"self-test passed: {len(cases)} cases")
    return 0


# ---------------------------------------------------------------------------------------------
# CLI


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, and an exit code distinct from 2
        sys.stderr.write(f"foxglove_client: usage error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def _positive(kind):
    def conv(text):
        value = kind(text)
        if not value > 0 or (isinstance(value, float) and not math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"must be > 0: {text}")
        return value
    return conv


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    p = _ArgumentParser(description="Foxglove WebSocket protocol (foxglove.websocket.v1) test client")
    p.add_argument("--url", help="ws://host:port of the server")
    p.add_argument("--topics", help="comma-separated topics (default: all advertised)")
    p.add_argument("--messages", type=_positive(int), help="messages per topic to receive")
    p.add_argument("--duration", type=_positive(float), help="seconds to receive messages")
    p.add_argument("--timeout", type=_positive(float), default=DEFAULT_TIMEOUT_S,
                   help="seconds for connect+serverInfo+advertise; also bounds the receive phase "
                        "when no --duration is given (default %(default)s)")
    p.add_argument("--subprotocols", default=",".join(DEFAULT_SUBPROTOCOLS),
                   help="comma-separated subprotocols to offer (default %(default)s)")
    p.add_argument("--counts-only", action="store_true",
                   help="leave the messages out of the output (counts and rates stay)")
    p.add_argument("--self-test", action="store_true",
                   help="run against an in-process spec server and check the output")
    args = p.parse_args(argv)

    if args.self_test:
        return asyncio.run(_self_test())
    if not args.url:
        p.error("--url is required (or --self-test)")
    topics = [t for t in (args.topics or "").split(",") if t] or None
    subprotocols = [s for s in args.subprotocols.split(",") if s]
    if not subprotocols:
        p.error("--subprotocols is empty")
    client = FoxgloveClient(args.url, topics=topics, messages=args.messages,
                            duration=args.duration, timeout=args.timeout,
                            subprotocols=subprotocols)
    try:
        result = asyncio.run(client.run())
    except IncompleteMessages as exc:
        sys.stdout.write(json.dumps(exc.result) + "\n")
        sys.stderr.write(f"foxglove_client: {_one_line(exc)}\n")
        return exc.exit_code
    except ClientError as exc:
        sys.stderr.write(f"foxglove_client: {_one_line(exc)}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("foxglove_client: interrupted\n")
        return 130
    if args.counts_only:
        result.pop("messages", None)
    sys.stdout.write(json.dumps(result) + "\n")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
