"""XCP reads the C core's state through its live struct (``state_view``): the measurement image
after each step is byte for byte the one the Python core gives."""

from c_helpers import calibrations, event_inputs, needs_c

from dbc.network import load_network
from ecu.ccore import CCore
from ecu.cores import PythonCore
from ecu.io import outputs_to_raw
from ecu.xcp_memory import XcpMemory


@needs_c
def test_the_measurement_image_is_the_same_from_either_core():
    cal = calibrations()["feedforward-10ms"]
    net = load_network()
    cores = (PythonCore(cal), CCore(cal))
    memories = (XcpMemory(cal, net), XcpMemory(cal, net))
    first, last = memories[0].meas[0], memories[0].meas[-1]
    span = last.address + last.size - first.address
    changed = 0
    for x in event_inputs("feedforward-10ms", "tip-in", 1):
        images = []
        for core, mem in zip(cores, memories, strict=True):
            mem.update(outputs_to_raw(core.step(x)), core.state_view)
            images.append(mem.read(first.address, span))
        assert images[0] == images[1]
        changed += images[0] != bytes(span)
    assert changed > 0
