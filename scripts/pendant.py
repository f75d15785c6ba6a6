#!/usr/bin/python3
"""Simulated enabling-device / pendant unit for the wtp box (board/can.md).

Sends the pendant frame (id 0x181, DLC 8) every 10 ms with the alive counter
and the CRC-8 SAE J1850, from its start (the device `released` until told
otherwise) and between script events, so the box, which waits for a first
valid frame, becomes ready at once and needs no `reset`; and shows the box's frames (heartbeat, EMCY,
diagnostics) decoded with board/wtp.dbc (parsed here; no cantools needed).

Buses:
  --bus socketcan --channel vcan0      SocketCAN (python3-can, or the socket module)
  --bus udp --port N                   16-byte struct can_frame records in UDP on
                                       loopback: the box listens on N, this script
                                       binds N+1 (--local-port) and sends to N.

Interactive (a terminal, no --script): keys
  c center   r release   p panic
  k record_point   t record_toggle   y play   s stop   x reset   b bias
  m mode   n step_fwd   v step_back   + speed_up   - speed_down   i identify
  u touch_up   d delete_point
  e toggle bad CRC   q quit
Scripted (non-interactive, for tests):
  --script "0:released 0.5:center 2:record_point 3:released"
  events are TIME:WORD, WORD one of released|center|panic, a button name
  (pressed for --press-s), or silent|talk (stop / resume sending),
  bad_crc|good_crc. Runs for --duration s (default: last event + 1 s) and
  prints every received frame, decoded, one per line (--json: JSON lines).
CANopen client (the box is a CiA 301 slave, node --node-id; no pendant
frames are sent in this mode, the script exits when done):
  --nmt start|stop|preop|reset|reset-comm   NMT command to --node-id (--nmt-all: to node 0 = all)
  --sdo-read IDX:SUB[:TYPE]                 SDO upload, e.g. --sdo-read 0x1008:0
  --sdo-write IDX:SUB[:TYPE]=VALUE          SDO download, e.g. --sdo-write 0x1017:0=200
  repeatable, run in command-line order; TYPE (u8 u16 u32 i8 i16 i32 f32 str)
  defaults to the DataType of the entry in board/wtp.eds (--eds); each result
  is printed on one line (--json: JSON lines).
Exit status: 0 ok, 1 bus error, 2 usage error, 3 SDO abort or no answer.
"""
import argparse
import json
import os
import re
import select
import socket
import struct
import sys
import time

# Bit i of the button mask: buttons 0-5 in byte 1, 6-13 in byte 2 (board/can.md, "Pendant frame 0x181").
BUTTONS = ["record_point", "record_toggle", "play", "stop", "reset", "bias",
           "mode", "step_fwd", "step_back", "speed_up", "speed_down", "identify",
           "touch_up", "delete_point"]
POSITIONS = {"released": 0, "center": 1, "panic": 2}
PENDANT_ID = 0x181
RECORD = struct.Struct("<IB3x8s")  # struct can_frame: can_id (LE), can_dlc, pad, res0, res1, data[8]


def crc8_j1850(data):
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, xor-out 0xFF (check "123456789" = 0x4B)."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def pendant_frame(chan_a, chan_b, buttons, counter, bad_crc=False):
    """The 8 data bytes of a pendant frame."""
    d = bytearray(8)
    d[0] = (chan_a & 3) | ((chan_b & 3) << 2)
    d[1] = buttons & 0x3F
    d[2] = (buttons >> 6) & 0xFF
    d[6] = counter & 0x0F
    d[7] = crc8_j1850(d[:7])
    if bad_crc:
        d[7] ^= 0xFF
    return bytes(d)


# ---------------------------------------------------------------- DBC

class Signal:
    def __init__(self, name, mux, start, length, intel, signed, factor, offset, vmin, vmax, unit):
        self.name, self.start, self.length = name, start, length
        self.is_mux = mux == "M"
        self.mux_value = int(mux[1:]) if mux and mux.startswith("m") else None
        self.intel, self.signed = intel, signed
        self.factor, self.offset, self.min, self.max, self.unit = factor, offset, vmin, vmax, unit
        self.values = {}

    def decode(self, data):
        if not self.intel:
            raise ValueError("Motorola byte order not supported: " + self.name)
        raw = (int.from_bytes(bytes(data).ljust(8, b"\0"), "little") >> self.start) & ((1 << self.length) - 1)
        if self.signed and raw >> (self.length - 1):
            raw -= 1 << self.length
        if self.factor == 1 and self.offset == 0:
            return raw
        return raw * self.factor + self.offset


class Message:
    def __init__(self, frame_id, name, dlc, sender):
        self.id, self.name, self.dlc, self.sender = frame_id, name, dlc, sender
        self.signals = []

    def decode(self, data):
        mux = None
        for s in self.signals:
            if s.is_mux:
                mux = s.decode(data)
        out = {}
        for s in self.signals:
            if s.mux_value is not None and s.mux_value != mux:
                continue
            out[s.name] = s.decode(data)
        return out


BO_RE = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)")
SG_RE = re.compile(r"^\s*SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([^,]+),([^)]+)\)\s*"
                   r"\[([^|]+)\|([^\]]+)\]\s*\"([^\"]*)\"")
VAL_RE = re.compile(r"^VAL_\s+(\d+)\s+(\w+)\s+(.*);")


def parse_dbc(path):
    """{frame id: Message} from a Vector DBC file (BO_, SG_, VAL_)."""
    msgs = {}
    cur = None
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            m = BO_RE.match(line)
            if m:
                cur = Message(int(m.group(1)), m.group(2), int(m.group(3)), m.group(4))
                msgs[cur.id] = cur
                continue
            m = SG_RE.match(line)
            if m and cur is not None:
                cur.signals.append(Signal(m.group(1), m.group(2), int(m.group(3)), int(m.group(4)),
                                          m.group(5) == "1", m.group(6) == "-", float(m.group(7)),
                                          float(m.group(8)), float(m.group(9)), float(m.group(10)), m.group(11)))
                continue
            if not line.strip():
                cur = None
            m = VAL_RE.match(line)
            if m and int(m.group(1)) in msgs:
                pairs = re.findall(r'(-?\d+)\s+"([^"]*)"', m.group(3))
                for s in msgs[int(m.group(1))].signals:
                    if s.name == m.group(2):
                        s.values = {int(k): v for k, v in pairs}
    return msgs


def decode_frame(msgs, node_id, frame_id, data, extra_ids=None):
    """(name, {signal: value}) of a received frame; ids of node-dependent CANopen frames are mapped."""
    key = dbc_key(frame_id, node_id, extra_ids)
    m = msgs.get(key) if key is not None else None
    if m is None:
        return "0x%03X" % frame_id, {"raw": bytes(data).hex()}
    vals = m.decode(data)
    for s in m.signals:
        if s.name in vals and s.values and vals[s.name] in s.values:
            vals[s.name] = s.values[vals[s.name]]
    return m.name, vals


# CANopen COB-ID bases of the node-relative frames (the DBC shows them for node 0x10).
DBC_NODE = 0x10
NODE_BASES = (0x080, 0x180, 0x280, 0x380, 0x480, 0x580, 0x600, 0x700)


def dbc_key(frame_id, node_id, extra_ids=None):
    """The DBC id of a received frame: node-relative ids of node_id map to node 0x10's,
    configured TPDO ids (extra_ids: {received id: DBC id}) to the DBC's."""
    if extra_ids and frame_id in extra_ids:
        return extra_ids[frame_id]
    for base in NODE_BASES:
        if frame_id == base + node_id:
            return base + DBC_NODE
    for base in NODE_BASES:  # another node's frame that only looks like node 0x10's
        if node_id != DBC_NODE and frame_id == base + DBC_NODE:
            return None
    return frame_id


# ---------------------------------------------------------------- buses

class UdpBus:
    def __init__(self, host, port, local_port):
        self.dest = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.send_errors = 0

    def send(self, frame_id, data):
        try:
            self.sock.sendto(RECORD.pack(frame_id, len(data), bytes(data).ljust(8, b"\0")), self.dest)
        except OSError:
            self.send_errors += 1  # box not listening yet: keep going

    def recv(self):
        out = []
        while True:
            try:
                pkt = self.sock.recv(4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            for i in range(0, len(pkt) - len(pkt) % 16, 16):
                can_id, dlc, data = RECORD.unpack_from(pkt, i)
                if dlc <= 8:
                    out.append((can_id, data[:dlc]))
        return out

    def close(self):
        self.sock.close()


class SocketCanBus:
    def __init__(self, channel):
        self.bus = None
        self.sock = None
        self.send_errors = 0
        try:
            import can  # python3-can
            self.can = can
            self.bus = can.interface.Bus(channel=channel, interface="socketcan")
        except ImportError:
            self.sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
            self.sock.bind((channel,))
            self.sock.setblocking(False)

    def send(self, frame_id, data):
        try:
            if self.bus is not None:
                self.bus.send(self.can.Message(arbitration_id=frame_id, data=bytes(data), is_extended_id=False))
            else:
                self.sock.send(RECORD.pack(frame_id, len(data), bytes(data).ljust(8, b"\0")))
        except Exception:  # tx queue full, interface down: counted, never fatal
            self.send_errors += 1

    def recv(self):
        out = []
        if self.bus is not None:
            while True:
                m = self.bus.recv(timeout=0)
                if m is None:
                    break
                if not m.is_error_frame and not m.is_remote_frame:
                    out.append((m.arbitration_id, bytes(m.data)))
        else:
            while True:
                try:
                    pkt = self.sock.recv(16)
                except (BlockingIOError, InterruptedError):
                    break
                can_id, dlc, data = RECORD.unpack(pkt)
                if not can_id & 0xE0000000:
                    out.append((can_id & 0x7FF, data[:min(dlc, 8)]))
        return out

    def close(self):
        if self.bus is not None:
            self.bus.shutdown()
        if self.sock is not None:
            self.sock.close()


# ---------------------------------------------------------------- pendant state

class Pendant:
    def __init__(self, args):
        self.position = POSITIONS["released"]
        self.pressed_until = {}  # button -> time its level drops
        self.counter = 0
        self.bad_crc = args.bad_crc
        self.stuck_counter = args.stuck_counter
        self.disagree = args.disagree
        self.silent = False
        self.press_s = args.press_s

    def press(self, name, now):
        self.pressed_until[name] = now + self.press_s

    def frame(self, now):
        buttons = 0
        for i, b in enumerate(BUTTONS):
            if self.pressed_until.get(b, -1.0) > now:
                buttons |= 1 << i
        if not self.stuck_counter:
            self.counter = (self.counter + 1) & 0x0F
        chan_b = self.position
        if self.disagree and self.position == POSITIONS["center"]:
            chan_b = POSITIONS["released"]
        return pendant_frame(self.position, chan_b, buttons, self.counter, self.bad_crc)

    def apply(self, word, now):
        if word in POSITIONS:
            self.position = POSITIONS[word]
        elif word in BUTTONS:
            self.press(word, now)
        elif word == "silent":
            self.silent = True
        elif word == "talk":
            self.silent = False
        elif word == "bad_crc":
            self.bad_crc = True
        elif word == "good_crc":
            self.bad_crc = False
        else:
            raise ValueError(word)


def parse_script(text):
    events = []
    words = set(POSITIONS) | set(BUTTONS) | {"silent", "talk", "bad_crc", "good_crc"}
    for tok in text.split():
        t, sep, word = tok.partition(":")
        try:
            tv = float(t)
        except ValueError:
            tv = -1.0
        if not sep or tv < 0 or word not in words:
            raise ValueError("bad script event '%s' (TIME:WORD, WORD in %s)" % (tok, "|".join(sorted(words))))
        events.append((tv, word))
    events.sort(key=lambda e: e[0])
    return events



# ---------------------------------------------------------------- CANopen client

NMT_COMMANDS = {"start": 0x01, "stop": 0x02, "preop": 0x80, "reset": 0x81, "reset-comm": 0x82}
NMT_STATES = {0x00: "boot_up", 0x04: "stopped", 0x05: "operational", 0x7F: "pre_operational"}
SDO_ABORTS = {
    0x05030000: "toggle bit not alternated",
    0x05040000: "SDO protocol timed out",
    0x05040001: "command specifier not valid or unknown",
    0x06010000: "unsupported access to an object",
    0x06010001: "attempt to read a write-only object",
    0x06010002: "attempt to write a read-only object",
    0x06020000: "object does not exist",
    0x06070010: "length of service parameter does not match",
    0x06070012: "length of service parameter too high",
    0x06070013: "length of service parameter too low",
    0x06090011: "sub-index does not exist",
    0x06090030: "invalid value for parameter",
    0x06090031: "value of parameter written too high",
    0x06090032: "value of parameter written too low",
    0x08000000: "general error",
}
# TYPE -> (CiA 301 data type, struct format or None for strings)
SDO_TYPES = {"u8": (0x0005, "<B"), "u16": (0x0006, "<H"), "u32": (0x0007, "<I"), "i8": (0x0002, "<b"),
             "i16": (0x0003, "<h"), "i32": (0x0004, "<i"), "f32": (0x0008, "<f"), "str": (0x0009, None),
             "bool": (0x0001, "<B")}
TYPE_OF_CODE = {code: name for name, (code, _) in SDO_TYPES.items()}


class SdoError(Exception):
    """An SDO transfer failed: abort received (code) or no / a wrong answer (code None)."""

    def __init__(self, text, code=None):
        Exception.__init__(self, text)
        self.code = code


def parse_eds(path):
    """{(index, sub): (ParameterName, DataType)} from a CiA 306 EDS file; {} if it cannot be read."""
    out = {}
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError:
        return out
    section, keys = None, {}

    def flush():
        if section is None or "DataType" not in keys:
            return
        m = re.match(r"^([0-9A-Fa-f]{4})(?:sub([0-9A-Fa-f]+))?$", section)
        if m:
            out[(int(m.group(1), 16), int(m.group(2), 16) if m.group(2) else 0)] = (
                keys.get("ParameterName", ""), int(keys["DataType"], 0))

    for line in text.splitlines():
        line = line.strip()
        if line.startswith("["):
            flush()
            section, keys = line[1:line.find("]")], {}
        elif "=" in line and not line.startswith(";"):
            k, v = line.split("=", 1)
            keys[k.strip()] = v.strip()
    flush()
    return out


def parse_entry(text):
    """'IDX:SUB[:TYPE]' -> (index, sub, type or None)."""
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise ValueError("expected IDX:SUB[:TYPE], got '%s'" % text)
    index, sub = int(parts[0], 0), int(parts[1], 0)
    if not 0 <= index <= 0xFFFF or not 0 <= sub <= 0xFF:
        raise ValueError("index or sub-index out of range in '%s'" % text)
    typ = parts[2] if len(parts) == 3 else None
    if typ is not None and typ not in SDO_TYPES:
        raise ValueError("unknown type '%s' (one of %s)" % (typ, " ".join(sorted(SDO_TYPES))))
    return index, sub, typ


def encode_value(typ, text):
    fmt = SDO_TYPES[typ][1]
    if fmt is None:
        return text.encode("latin-1")
    if typ == "f32":
        return struct.pack(fmt, float(text))
    return struct.pack(fmt, int(text, 0))


def decode_value(typ, data):
    fmt = SDO_TYPES.get(typ, (0, "raw"))[1] if typ else "raw"
    if fmt == "raw":
        return data.hex()
    if fmt is None:
        return data.decode("latin-1")
    if len(data) != struct.calcsize(fmt):
        return data.hex()
    return struct.unpack(fmt, data)[0]


class SdoClient:
    """Expedited and segmented SDO upload / download to one node (CiA 301), one request at a time."""

    def __init__(self, bus, node_id, timeout_s):
        self.bus, self.node, self.timeout = bus, node_id, timeout_s
        self.seen = []  # other frames received meanwhile: (id, data)

    def _exchange(self, data, index, sub):
        self.bus.send(0x600 + self.node, bytes(data))
        end = time.monotonic() + self.timeout
        while time.monotonic() < end:
            for frame_id, d in self.bus.recv():
                if frame_id != 0x580 + self.node:
                    self.seen.append((frame_id, d))
                    continue
                if len(d) != 8:
                    continue
                if d[0] >> 5 == 4:
                    code = struct.unpack_from("<I", d, 4)[0]
                    raise SdoError("abort 0x%08X (%s)" % (code, SDO_ABORTS.get(code, "?")), code)
                return d
            time.sleep(0.001)
        raise SdoError("no answer from node 0x%02X within %.2f s" % (self.node, self.timeout))

    def _abort(self, index, sub, code):
        self.bus.send(0x600 + self.node, bytes([0x80, index & 0xFF, index >> 8, sub]) + struct.pack("<I", code))

    def upload(self, index, sub):
        mux = bytes([index & 0xFF, index >> 8, sub])
        r = self._exchange(bytes([0x40]) + mux + bytes(4), index, sub)
        if r[0] >> 5 != 2 or r[1:4] != mux:
            raise SdoError("unexpected answer %s" % r.hex())
        if r[0] & 0x02:  # expedited
            n = (r[0] >> 2) & 3 if r[0] & 1 else 0
            return bytes(r[4:8 - n])
        size = struct.unpack_from("<I", r, 4)[0] if r[0] & 1 else None
        data, toggle = b"", 0
        while True:
            r = self._exchange(bytes([0x60 | (toggle << 4)]) + bytes(7), index, sub)
            if r[0] >> 5 != 0 or (r[0] >> 4) & 1 != toggle:
                self._abort(index, sub, 0x05030000)
                raise SdoError("bad upload segment %s" % r.hex())
            data += bytes(r[1:8 - ((r[0] >> 1) & 7)])
            if r[0] & 1:
                break
            toggle ^= 1
            if len(data) > 1 << 20:
                self._abort(index, sub, 0x08000000)
                raise SdoError("upload too long")
        if size is not None and len(data) != size:
            raise SdoError("upload of %d bytes, %d announced" % (len(data), size))
        return data

    def download(self, index, sub, value):
        mux = bytes([index & 0xFF, index >> 8, sub])
        if 1 <= len(value) <= 4:  # expedited, size indicated
            r = self._exchange(bytes([0x23 | ((4 - len(value)) << 2)]) + mux + value.ljust(4, b"\0"), index, sub)
            if r[0] != 0x60 or r[1:4] != mux:
                raise SdoError("unexpected answer %s" % r.hex())
            return
        r = self._exchange(bytes([0x21]) + mux + struct.pack("<I", len(value)), index, sub)
        if r[0] != 0x60 or r[1:4] != mux:
            raise SdoError("unexpected answer %s" % r.hex())
        pos, toggle = 0, 0
        while True:
            chunk = value[pos:pos + 7]
            pos += len(chunk)
            last = pos >= len(value)
            cmd = (toggle << 4) | ((7 - len(chunk)) << 1) | (1 if last else 0)
            r = self._exchange(bytes([cmd]) + chunk.ljust(7, b"\0"), index, sub)
            if r[0] != 0x20 | (toggle << 4):
                raise SdoError("bad download segment answer %s" % r.hex())
            if last:
                return
            toggle ^= 1


class OpAction(argparse.Action):
    """Collects --nmt / --sdo-read / --sdo-write in command-line order."""

    def __call__(self, parser, namespace, values, option_string=None):
        ops = getattr(namespace, "ops", None) or []
        ops.append((self.dest, values))
        namespace.ops = ops


def run_client(args, bus):
    """Runs the NMT / SDO operations in order; returns the exit status."""
    eds = parse_eds(args.eds)
    sdo = SdoClient(bus, args.node_id, args.timeout)
    status = 0

    def report(obj, text):
        if args.json:
            print(json.dumps(obj))
        else:
            print(text)
        sys.stdout.flush()

    for kind, text in args.ops:
        if kind == "nmt":
            node = 0 if args.nmt_all else args.node_id
            bus.recv()  # what is queued predates the command
            bus.send(0x000, bytes([NMT_COMMANDS[text], node]))
            # the node's heartbeats show the new state (none if 0x1017 is 0); a heartbeat
            # already on its way may still show the old one: wait for the expected state
            want = {"start": 0x05, "stop": 0x04, "preop": 0x7F, "reset": 0x00, "reset-comm": 0x00}[text]
            state = None
            end = time.monotonic() + args.timeout
            while time.monotonic() < end and state != want:
                for frame_id, d in bus.recv():
                    if frame_id == 0x700 + args.node_id and len(d) == 1 and state != want:
                        state = d[0]
                time.sleep(0.001)
            shown = None if state is None else NMT_STATES.get(state, "0x%02X" % state)
            report({"op": "nmt", "command": text, "node": node, "heartbeat": shown},
                   "nmt %s node 0x%02X: heartbeat %s" % (text, node, shown or "not seen"))
            continue
        try:
            spec, _, value_text = text.partition("=")
            index, sub, typ = parse_entry(spec)
            name, code = eds.get((index, sub), ("", None))
            if typ is None:
                typ = TYPE_OF_CODE.get(code)
            where = "0x%04X:%d" % (index, sub)
            if kind == "sdo_read":
                data = sdo.upload(index, sub)
                value = decode_value(typ, data)
                report({"op": "read", "index": index, "sub": sub, "name": name, "type": typ, "value": value,
                        "raw": data.hex()}, "%s %s = %s" % (where, name or "?", value))
            else:
                if typ is None:
                    raise ValueError("%s: no type in %s: give IDX:SUB:TYPE=VALUE" % (where, args.eds))
                sdo.download(index, sub, encode_value(typ, value_text))
                report({"op": "write", "index": index, "sub": sub, "name": name, "type": typ, "value": value_text},
                       "%s %s := %s" % (where, name or "?", value_text))
        except (ValueError, struct.error) as e:
            print("pendant.py: %s" % e, file=sys.stderr)
            return 2
        except SdoError as e:
            report({"op": "read" if kind == "sdo_read" else "write", "entry": text, "error": str(e),
                    "abort": e.code}, "%s: %s" % (text, e))
            status = 3
    return status

# ---------------------------------------------------------------- display

def fmt_vals(vals):
    parts = []
    for k, v in vals.items():
        parts.append("%s=%s" % (k, ("%.4g" % v) if isinstance(v, float) else v))
    return " ".join(parts)


class Display:
    KEYS = {"c": "center", "r": "released", "p": "panic", "k": "record_point", "t": "record_toggle",
            "y": "play", "s": "stop", "x": "reset", "b": "bias", "m": "mode", "n": "step_fwd",
            "v": "step_back", "+": "speed_up", "-": "speed_down", "i": "identify", "u": "touch_up",
            "d": "delete_point"}

    def __init__(self):
        self.latest = {}
        self.emcy = []
        self.last_draw = 0.0

    def feed(self, name, vals, now):
        if name == "Emcy":
            self.emcy.append("%.2f %s" % (now, fmt_vals(vals)))
            self.emcy = self.emcy[-3:]
        self.latest[name] = vals

    def draw(self, pendant, now, bus):
        if now - self.last_draw < 0.1:
            return
        self.last_draw = now
        pos = [k for k, v in POSITIONS.items() if v == pendant.position][0]
        lines = ["\x1b[H\x1b[J wtp pendant  t=%.1f s  device=%s  bad_crc=%s  send_errors=%d" %
                 (now, pos, pendant.bad_crc, bus.send_errors),
                 " keys: c center, r release, p panic, k record_point, t record_toggle, y play, s stop,"
                 " x reset, b bias, e bad CRC, q quit", ""]
        state = self.latest.get("WTP_State")
        if state is not None:
            # The edge of the arm the operator is pushing against (board/robot.md "Edges").
            lines += [" state %s  fault %s  edge %s" % (state.get("State", "?"), state.get("Fault", "?"),
                                                      state.get("Edge", "?")), ""]
        for name in ("Heartbeat", "WTP_State", "WTP_Motion", "WTP_OpForce", "WTP_OpTorque", "WTP_Slot",
                     "WTP_C4gLink", "WTP_CanBus", "WTP_Tool"):
            if name in self.latest:
                lines.append(" %-13s %s" % (name, fmt_vals(self.latest[name])))
        lines.append("")
        lines += [" EMCY " + e for e in self.emcy]
        sys.stdout.write("\r\n".join(lines) + "\r\n")
        sys.stdout.flush()


# ---------------------------------------------------------------- main

def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description="Simulated enabling-device / pendant unit of the wtp box.")
    ap.add_argument("--bus", choices=["socketcan", "udp"], default="udp")
    ap.add_argument("--channel", default="vcan0", help="SocketCAN interface")
    ap.add_argument("--host", default="127.0.0.1", help="udp: box address (loopback)")
    ap.add_argument("--port", type=int, default=11898, help="udp: the box's port (can.udp_port)")
    ap.add_argument("--local-port", type=int, default=0, help="udp: our port (default port + 1)")
    ap.add_argument("--dbc", default=os.path.join(here, "..", "board", "wtp.dbc"))
    ap.add_argument("--node-id", type=lambda s: int(s, 0), default=0x10)
    ap.add_argument("--script", help='events "TIME:WORD ..." (non-interactive)')
    ap.add_argument("--duration", type=float, help="s to run in script mode (default last event + 1)")
    ap.add_argument("--period-ms", type=float, default=10.0, help="pendant frame period")
    ap.add_argument("--press-s", type=float, default=0.1, help="how long a button is held")
    ap.add_argument("--bad-crc", action="store_true", help="send every frame with a wrong CRC")
    ap.add_argument("--stuck-counter", action="store_true", help="never advance the alive counter")
    ap.add_argument("--disagree", action="store_true", help="channel B stays released when A is center")
    ap.add_argument("--json", action="store_true", help="script mode: print received frames as JSON lines")
    ap.add_argument("--quiet", action="store_true", help="script mode: print nothing but the summary")
    ap.add_argument("--torque-id", type=lambda s: int(s, 0), help="COB-ID the box sends WTP_OpTorque on "
                    "(can.torque_cob_id; default: the DBC's)")
    ap.add_argument("--slot-id", type=lambda s: int(s, 0), help="COB-ID of WTP_Slot (can.slot_cob_id)")
    ap.add_argument("--bus-id", type=lambda s: int(s, 0), help="COB-ID of WTP_CanBus (can.bus_cob_id)")
    ap.add_argument("--tool-id", type=lambda s: int(s, 0), help="COB-ID of WTP_Tool (can.tool_cob_id)")
    ap.add_argument("--nmt", dest="nmt", action=OpAction, choices=sorted(NMT_COMMANDS),
                    help="client: NMT command to --node-id")
    ap.add_argument("--nmt-all", action="store_true", help="client: send NMT commands to node 0 (all nodes)")
    ap.add_argument("--sdo-read", dest="sdo_read", action=OpAction, metavar="IDX:SUB[:TYPE]",
                    help="client: SDO upload (repeatable)")
    ap.add_argument("--sdo-write", dest="sdo_write", action=OpAction, metavar="IDX:SUB[:TYPE]=VALUE",
                    help="client: SDO download (repeatable)")
    ap.add_argument("--eds", default=os.path.join(here, "..", "board", "wtp.eds"), help="client: types and names")
    ap.add_argument("--timeout", type=float, default=1.0, help="client: s to wait for each answer")
    args = ap.parse_args(argv)
    ops = getattr(args, "ops", None) or []
    args.ops = ops

    events = []
    if args.script is not None:
        try:
            events = parse_script(args.script)
        except ValueError as e:
            print("pendant.py: %s" % e, file=sys.stderr)
            return 2
    if args.period_ms <= 0 or args.press_s <= 0:
        print("pendant.py: --period-ms and --press-s must be > 0", file=sys.stderr)
        return 2
    if ops and args.script is not None:
        print("pendant.py: --script and the client options (--nmt, --sdo-read, --sdo-write) exclude each other",
              file=sys.stderr)
        return 2
    if ops and args.timeout <= 0:
        print("pendant.py: --timeout must be > 0", file=sys.stderr)
        return 2
    for kind, text in ops:
        if kind != "nmt":
            try:
                parse_entry(text.partition("=")[0])
            except ValueError as e:
                print("pendant.py: %s" % e, file=sys.stderr)
                return 2
            if kind == "sdo_write" and "=" not in text:
                print("pendant.py: --sdo-write %s: expected IDX:SUB[:TYPE]=VALUE" % text, file=sys.stderr)
                return 2
    interactive = not ops and args.script is None and sys.stdin.isatty() and sys.stdout.isatty()
    if not ops and args.script is None and not interactive and args.duration is None:
        print("pendant.py: not a terminal: give --script (and/or --duration)", file=sys.stderr)
        return 2
    try:
        msgs = parse_dbc(args.dbc)
    except OSError as e:
        print("pendant.py: cannot read DBC %s: %s" % (args.dbc, e), file=sys.stderr)
        return 2
    try:
        if args.bus == "udp":
            bus = UdpBus(args.host, args.port, args.local_port or args.port + 1)
        else:
            bus = SocketCanBus(args.channel)
    except Exception as e:  # no AF_CAN, no interface, port in use
        print("pendant.py: cannot open %s bus: %s" % (args.bus, e), file=sys.stderr)
        return 1

    if ops:
        try:
            return run_client(args, bus)
        finally:
            bus.close()

    extra_ids = {}
    for opt, name in ((args.torque_id, "WTP_OpTorque"), (args.slot_id, "WTP_Slot"), (args.bus_id, "WTP_CanBus"),
                      (args.tool_id, "WTP_Tool")):
        if opt is not None:
            for m in msgs.values():
                if m.name == name:
                    extra_ids[opt] = m.id
    duration = args.duration
    if duration is None and not interactive:
        duration = (events[-1][0] if events else 0.0) + 1.0
    pendant = Pendant(args)
    display = Display() if interactive else None
    counts = {}
    period = args.period_ms / 1000.0
    old_tty = None
    if interactive:
        import termios
        import tty
        old_tty = termios.tcgetattr(sys.stdin.fileno())
        tty.setcbreak(sys.stdin.fileno())
    t0 = time.monotonic()
    next_tx = t0
    ev = 0
    try:
        while True:
            now = time.monotonic() - t0
            if duration is not None and now >= duration:
                break
            while ev < len(events) and events[ev][0] <= now:
                pendant.apply(events[ev][1], now)
                ev += 1
            if interactive:
                r, _, _ = select.select([sys.stdin], [], [], 0)
                if r:
                    ch = sys.stdin.read(1)
                    if ch == "q":
                        break
                    if ch == "e":
                        pendant.bad_crc = not pendant.bad_crc
                    elif ch in Display.KEYS:
                        pendant.apply(Display.KEYS[ch], now)
            if time.monotonic() >= next_tx:
                if not pendant.silent:
                    bus.send(PENDANT_ID, pendant.frame(now))
                next_tx += period
                if next_tx < time.monotonic() - period:  # fell behind (suspended): no burst
                    next_tx = time.monotonic() + period
            for frame_id, data in bus.recv():
                name, vals = decode_frame(msgs, args.node_id, frame_id, data, extra_ids)
                counts[name] = counts.get(name, 0) + 1
                if display is not None:
                    display.feed(name, vals, now)
                elif not args.quiet:
                    if args.json:
                        print(json.dumps({"t": round(now, 4), "id": frame_id, "name": name, "signals": vals}))
                    else:
                        print("%.4f 0x%03X %s %s" % (now, frame_id, name, fmt_vals(vals)))
            if display is not None:
                display.draw(pendant, now, bus)
            sleep = min(next_tx - time.monotonic(), 0.002)
            if sleep > 0:
                time.sleep(sleep)
    except KeyboardInterrupt:
        pass
    finally:
        if old_tty is not None:
            import termios
            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, old_tty)
        bus.close()
    summary = " ".join("%s=%d" % kv for kv in sorted(counts.items()))
    print("pendant.py: received %s; send errors %d" % (summary or "nothing", bus.send_errors), file=sys.stderr)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
