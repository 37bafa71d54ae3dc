"""MAVLink-FTP refusal: every FILE_TRANSFER_PROTOCOL request gets a NAK at once.

The vehicle has no file system to offer. MAVProxy (and QGroundControl) first try to fetch the
parameters as ``@PARAM/param.pck`` over FTP; without an answer they wait for a timeout before
falling back to PARAM_REQUEST_LIST. A NAK makes them fall back immediately. Session resets
and terminations are acknowledged, since there is nothing to reset.
"""

from __future__ import annotations

import struct

from autopilot.mavlink.dialect import mavlink

# opcodes and NAK error codes from the MAVLink FTP specification
OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_LIST_DIRECTORY = 3
OP_OPEN_FILE_RO = 4
OP_OPEN_FILE_WO = 11
OP_CREATE_FILE = 6
OP_ACK = 128
OP_NAK = 129
ERR_FAIL = 1
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10

_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
PAYLOAD_LEN = 251


def reply(msg) -> "mavlink.MAVLink_file_transfer_protocol_message | None":
    """The ACK/NAK answering a FILE_TRANSFER_PROTOCOL request, or None for a malformed one."""
    payload = bytes(bytearray(int(b) & 0xFF for b in msg.payload))
    if len(payload) < _HEADER.size:
        return None
    seq, session, opcode, _size, _req, _burst, _pad, _offset = _HEADER.unpack_from(payload)
    if opcode in (OP_ACK, OP_NAK):
        return None  # a reply, not a request: nothing to answer
    if opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
        out_op, data = OP_ACK, b""
    elif opcode in (OP_LIST_DIRECTORY, OP_OPEN_FILE_RO, OP_OPEN_FILE_WO, OP_CREATE_FILE):
        out_op, data = OP_NAK, bytes([ERR_FILE_NOT_FOUND])
    else:
        out_op, data = OP_NAK, bytes([ERR_UNKNOWN_COMMAND])
    header = _HEADER.pack((seq + 1) & 0xFFFF, session, out_op, len(data), opcode, 0, 0, 0)
    body = (header + data).ljust(PAYLOAD_LEN, b"\x00")
    return mavlink.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), list(body))
