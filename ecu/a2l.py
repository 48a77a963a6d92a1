"""The A2L file (ASAM MCD-2 MC, ASAP2 1.71) of the clutch ECU, written from the tables the ECU
and the DBC use: the memory map (:mod:`ecu.xcp_memory`: addresses, types, the DBC's scaling and
units), the calibration limits (:mod:`ecu.limits`) and the XCP on CAN identifiers (the DBC's
XCP_CMD and XCP_RES). Never written by hand: ``hil a2l --out FILE``.

Contents: PROJECT/MODULE, MOD_COMMON (Intel byte order: MSB_LAST), MOD_PAR, one COMPU_METHOD
per scaling, a MEASUREMENT per measured value, a RECORD_LAYOUT and a CHARACTERISTIC (with its
accepted range) per calibration value, and the XCP on CAN IF_DATA (its A2ML declares the
parts used: the protocol layer's timing and sizes, the DAQ event, the CAN IDs and baud rate).
"""

from __future__ import annotations

from dbc.network import Network
from ecu.calibration import Calibration
from ecu.xcp import PACKET_BYTES
from ecu.xcp_memory import XcpMemory

__all__ = ["a2l_text"]

_TYPES = {(1, False): "UBYTE", (1, True): "SBYTE", (2, False): "UWORD", (2, True): "SWORD",
          (4, False): "ULONG", (4, True): "SLONG"}

#: the subset of the standard XCP / XCP on CAN A2ML that the IF_DATA below uses
_A2ML = """    /begin A2ML
      struct Protocol_Layer {
        uint;  /* XCP protocol layer version */
        uint; uint; uint; uint; uint; uint; uint;  /* T1 to T7, ms */
        uchar;  /* MAX_CTO */
        uint;   /* MAX_DTO */
        enum { "BYTE_ORDER_MSB_LAST" = 0, "BYTE_ORDER_MSB_FIRST" = 1 };
        enum { "ADDRESS_GRANULARITY_BYTE" = 1, "ADDRESS_GRANULARITY_WORD" = 2,
               "ADDRESS_GRANULARITY_DWORD" = 4 };
      };
      struct Event {
        char[101];  /* name */
        char[9];    /* short name */
        uint;       /* channel number */
        enum { "DAQ" = 1, "STIM" = 2, "DAQ_STIM" = 3 };
        uchar;      /* MAX_DAQ_LIST */
        uchar;      /* cycle */
        uchar;      /* time unit */
        uchar;      /* priority */
      };
      struct Daq {
        enum { "STATIC" = 0, "DYNAMIC" = 1 };
        uint;   /* MAX_DAQ */
        uint;   /* MAX_EVENT_CHANNEL */
        uchar;  /* MIN_DAQ */
        enum { "OPTIMISATION_TYPE_DEFAULT" = 0 };
        enum { "ADDRESS_EXTENSION_FREE" = 0 };
        enum { "IDENTIFICATION_FIELD_TYPE_ABSOLUTE" = 0 };
        enum { "GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE" = 1 };
        uchar;  /* MAX_ODT_ENTRY_SIZE_DAQ */
        enum { "NO_OVERLOAD_INDICATION" = 0 };
        taggedunion { block "EVENT" struct Event; };
      };
      struct CAN_Parameters {
        uint;  /* XCP on CAN version */
        taggedunion {
          "CAN_ID_MASTER" ulong;
          "CAN_ID_SLAVE" ulong;
          "BAUDRATE" ulong;
        };
      };
      block "IF_DATA" taggedunion if_data {
        "XCP" struct {
          taggedstruct {
            block "PROTOCOL_LAYER" struct Protocol_Layer;
            block "DAQ" struct Daq;
            block "XCP_ON_CAN" struct CAN_Parameters;
          };
        };
      };
    /end A2ML"""


def _number(x: float) -> str:
    return repr(float(x)) if x != int(x) or abs(x) >= 1e15 else str(int(x))


def _ident(name: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def a2l_text(cal: Calibration, net: Network, project: str = "antishuffle") -> str:
    """The whole A2L file for an ECU running ``cal`` on ``net`` (its XCP slave's memory)."""
    mem = XcpMemory(cal, net)
    lines = [
        "ASAP2_VERSION 1 71",
        f'/begin PROJECT {project} "Anti-shuffle AMT clutch ECU and its CAN rig"',
        '  /begin HEADER "written by hil a2l from the ECU\'s memory map and the DBC"',
        '    VERSION "1"',
        "  /end HEADER",
        '  /begin MODULE clutch_ecu "the clutch ECU (XCP on CAN slave)"',
        _A2ML, *_module_header(cal, net)]
    methods: dict[tuple[float, float, str], str] = {}
    for m in mem.meas:
        methods.setdefault((m.factor, m.offset, m.unit), f"CM_{len(methods)}")
    methods.setdefault((1.0, 0.0, ""), f"CM_{len(methods)}")
    for (factor, offset, unit), name in methods.items():
        lines += [f'    /begin COMPU_METHOD {name} "phys = {_number(factor)} * raw + '
                  f'{_number(offset)}"',
                  f'      LINEAR "%12.6" "{unit}"',
                  f"      COEFFS_LINEAR {_number(factor)} {_number(offset)}",
                  "    /end COMPU_METHOD"]
    lines += _measurements(mem, methods) + _characteristics(mem, methods[(1.0, 0.0, "")])
    lines += ["  /end MODULE", "/end PROJECT", ""]
    return "\n".join(lines)


def _module_header(cal: Calibration, net: Network) -> list[str]:
    """MOD_COMMON, MOD_PAR and the XCP on CAN IF_DATA."""
    cmd, res = net.spec("XCP_CMD").frame_id, net.spec("XCP_RES").frame_id
    period_ms = max(1, cal.task_period_us // 1000)
    return [
        '    /begin MOD_COMMON "Intel byte order, byte-aligned"',
        "      BYTE_ORDER MSB_LAST",
        "      ALIGNMENT_BYTE 1",
        "      ALIGNMENT_WORD 1",
        "      ALIGNMENT_LONG 1",
        "    /end MOD_COMMON",
        '    /begin MOD_PAR "clutch ECU memory map"',
        '      VERSION "1"',
        '      SUPPLIER "antishuffle"',
        '      CUSTOMER "antishuffle"',
        '      ECU "clutch_ecu"',
        "    /end MOD_PAR",
        "    /begin IF_DATA XCP",
        "      /begin PROTOCOL_LAYER",
        f"        0x0100 1000 1000 1000 1000 1000 1000 1000 {PACKET_BYTES} {PACKET_BYTES}",
        "        BYTE_ORDER_MSB_LAST ADDRESS_GRANULARITY_BYTE",
        "      /end PROTOCOL_LAYER",
        "      /begin DAQ",
        "        DYNAMIC 4 1 0 OPTIMISATION_TYPE_DEFAULT ADDRESS_EXTENSION_FREE",
        "        IDENTIFICATION_FIELD_TYPE_ABSOLUTE GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE 4",
        "        NO_OVERLOAD_INDICATION",
        "        /begin EVENT",
        f'          "task_{period_ms}ms" "task" 0 DAQ 255 {period_ms} 6 0',
        "        /end EVENT",
        "      /end DAQ",
        "      /begin XCP_ON_CAN",
        "        0x0100",
        f"        CAN_ID_MASTER 0x{cmd:X}",
        f"        CAN_ID_SLAVE 0x{res:X}",
        f"        BAUDRATE {net.bitrate_bit_s}",
        "      /end XCP_ON_CAN",
        "    /end IF_DATA",
    ]


def _measurements(mem: XcpMemory, methods: dict[tuple[float, float, str], str]) -> list[str]:
    lines = []
    for m in mem.meas:
        lo, hi = m.raw_range
        phys = sorted((lo * m.factor + m.offset, hi * m.factor + m.offset))
        lines += [f'    /begin MEASUREMENT {_ident(m.name)} "{m.description}"',
                  f"      {_TYPES[(m.size, m.signed)]} {methods[(m.factor, m.offset, m.unit)]}"
                  f" 0 0 {_number(phys[0])} {_number(phys[1])}",
                  f"      ECU_ADDRESS 0x{m.address:08X}",
                  "    /end MEASUREMENT"]
    return lines


def _characteristics(mem: XcpMemory, ident: str) -> list[str]:
    lines = ["    /begin RECORD_LAYOUT RL_SLONG",
             "      FNC_VALUES 1 SLONG COLUMN_DIR DIRECT",
             "    /end RECORD_LAYOUT"]
    for c in mem.chars:
        what = "calibration value" if c.writable else "fixed while the ECU runs"
        lines += [f'    /begin CHARACTERISTIC {_ident(c.name)} "{c.field}: {what}"',
                  f"      VALUE 0x{c.address:08X} RL_SLONG 0 {ident} {c.low} {c.high}"]
        if not c.writable:
            lines.append("      READ_ONLY")
        lines.append("    /end CHARACTERISTIC")
    return lines
