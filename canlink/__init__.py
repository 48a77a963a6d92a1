"""What a bus node runs on besides its logic and the DBC: opening a python-can bus
(:mod:`canlink.bus`), the rig's loopback transport (:mod:`canlink.relay`, python-can
interface ``relay``), and the real-time loop's helpers and process lifecycle
(:mod:`canlink.realtime`). The plant and the ECU both import it; it imports neither, nor the
harness, nor the DBC.
"""
