"""The numbers of XCP (ASAM MCD-1 XCP 1.x) the slave uses: packet size on classic CAN, packet
identifiers, resources, error codes."""

from __future__ import annotations

__all__ = ["ERR", "ERR_PID", "PACKET_BYTES", "RES", "RESOURCE_CAL_PAG", "RESOURCE_DAQ", "error"]

PACKET_BYTES = 8  # MAX_CTO = MAX_DTO: classic CAN
RES, ERR_PID = 0xFF, 0xFE  # positive response, error
RESOURCE_CAL_PAG, RESOURCE_DAQ = 0x01, 0x04

#: the XCP error codes this slave answers with
ERR = {"CMD_SYNCH": 0x00, "CMD_BUSY": 0x10, "DAQ_ACTIVE": 0x11, "CMD_UNKNOWN": 0x20,
       "CMD_SYNTAX": 0x21, "OUT_OF_RANGE": 0x22, "WRITE_PROTECTED": 0x23,
       "ACCESS_DENIED": 0x24, "ACCESS_LOCKED": 0x25, "MODE_NOT_VALID": 0x27,
       "SEQUENCE": 0x29, "DAQ_CONFIG": 0x2A, "MEMORY_OVERFLOW": 0x30}


def error(name: str) -> bytes:
    """The error packet for :data:`ERR` ``name``."""
    return bytes([ERR_PID, ERR[name]])
