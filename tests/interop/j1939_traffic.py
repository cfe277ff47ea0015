"""J1939 traffic made and received by can-j1939, the independent peer of tests/j1939.rs.

Usage: j1939_traffic.py DBC LOG.candump > expected.json

ECUs of the `can-j1939` package on a python-can virtual bus send, for about three
seconds: EEC1 (PGN 61444) from engines 0x00 and 0x01, CCVS1 (65265) from 0x00 and
0x0B, DM1 (65226) of 10 bytes by BAM from 0x00 and 0x03 at the same moments and of
8 bytes as one frame from 0x0B, and AirSuspensionState (proprietary A, 0xEF00) of 20
bytes from 0x2F to the rig PC 0xF9 by RTS/CTS (the rig PC's can-j1939 ECU answers
each window with a CTS and ends with the acknowledgement). Then, as raw frames: a BAM
from 0x17 that stops after its first packet, and an RTS from 0x2E that the sender
aborts after the CTS.

Every frame on the bus goes to LOG through python-can's candump writer (sorted by
time: frames of concurrent senders can reach the listener out of order). The rig
PC's can-j1939 ECU hands over every PGN it receives, transfers reassembled by
can-j1939; each is decoded by cantools with the DBC. Printed: per
`<Message>@0x<SA>` the list of [time_ns, {signal: value}], in order, and the frames
written. Nothing here comes from Bellows.
"""
import json
import math
import os
import sys
import threading
import time

import can
import cantools
import j1939

J1939_PGN_MASK_PDU1 = 0x3FF00


def pgn_of(frame_id):
    pgn = (frame_id >> 8) & 0x3FFFF
    return pgn & J1939_PGN_MASK_PDU1 if ((pgn >> 8) & 0xFF) < 240 else pgn


def name(address):
    return j1939.Name(
        arbitrary_address_capable=0,
        industry_group=j1939.Name.IndustryGroup.OnHighway,
        vehicle_system_instance=0,
        vehicle_system=0,
        function=0,
        function_instance=0,
        ecu_instance=0,
        manufacturer_code=666,
        identity_number=1000 + address,
    )


def time_ns(t):
    # As python-can's candump writer prints it: seconds with six decimals.
    whole, frac = f"{t:f}".split(".")
    return int(whole) * 1_000_000_000 + int(frac) * 1000


def main(dbc_path, log_path):
    db = cantools.database.load_file(dbc_path)
    by_pgn = {pgn_of(m.frame_id): m for m in db.messages if m.protocol == "j1939"}
    channel = f"bellows-j1939-{os.getpid()}"

    frames = []
    listening = threading.Event()
    stop = threading.Event()
    listener = can.Bus(interface="virtual", channel=channel)

    def listen():
        listening.set()
        while not stop.is_set():
            m = listener.recv(0.05)
            if m is not None:
                frames.append(m)

    th = threading.Thread(target=listen)
    th.start()
    listening.wait()

    received = []
    lock = threading.Lock()

    def on_pgn(priority, pgn, sa, timestamp, data):
        with lock:
            received.append((timestamp, pgn, sa, bytes(data)))

    rig_pc = j1939.ElectronicControlUnit()
    rig_pc.connect(interface="virtual", channel=channel)
    rig_pc.add_ca(controller_application=j1939.ControllerApplication(name(0xF9), 0xF9, bypass_address_claim=True))
    rig_pc.subscribe(on_pgn)

    vehicle = j1939.ElectronicControlUnit(max_cmdt_packets=2)
    vehicle.connect(interface="virtual", channel=channel)
    # The air-suspension controller takes the rig PC's CTS (it is addressed to it).
    vehicle.add_ca(controller_application=j1939.ControllerApplication(name(0x2F), 0x2F, bypass_address_claim=True))

    raw = can.Bus(interface="virtual", channel=channel)

    def send(message, sa, values, dest=None, length=None):
        m = db.get_message_by_name(message)
        data = list(m.encode(values, strict=False))
        if length is not None:
            data = data[:length]
        pgn = pgn_of(m.frame_id)
        pf = (pgn >> 8) & 0xFF
        ps = dest if pf < 240 else pgn & 0xFF
        assert vehicle.send_pgn((pgn >> 16) & 1, pf, ps, (m.frame_id >> 26) & 7, sa, data), (message, sa)

    start = time.time()
    k = 0
    counter = 0
    while time.time() - start < 3.0:
        t = time.time() - start
        send("EEC1", 0x00, {"EngineSpeed": 800 + 400 * math.sin(2 * math.pi * 0.5 * t),
                            "ActualEnginePercentTorque": round(40 * math.sin(t)), "EngineTorqueMode": 1,
                            "SourceAddressOfControllingDevice": 0})
        send("EEC1", 0x01, {"EngineSpeed": 1500 + 100 * t, "ActualEnginePercentTorque": -10, "EngineTorqueMode": 2,
                            "SourceAddressOfControllingDevice": 1})
        if k % 5 == 0:
            send("CCVS1", 0x00, {"WheelBasedVehicleSpeed": 30 + 5 * t, "ParkingBrakeSwitch": 0, "BrakeSwitch": 0})
            send("CCVS1", 0x0B, {"WheelBasedVehicleSpeed": 30.5 + 5 * t, "ParkingBrakeSwitch": 0, "BrakeSwitch": 1})
        if k % 12 == 3:
            counter += 1
            send("AirSuspensionState", 0x2F, {
                "BellowsPressureFL": 450_000 + 1000 * k, "BellowsPressureFR": 452_000, "BellowsPressureRL": 610_000,
                "BellowsPressureRR": 605_000 - 500 * k, "RideHeightFL": 0.0123, "RideHeightFR": -0.0042,
                "RideHeightRL": 0.1, "RideHeightRR": -0.1999, "sample_counter": counter, "LevelControlMode": 2,
            }, dest=0xF9)
        if k % 50 == 10:
            dtc = {"ProtectLampStatus": 0, "AmberWarningLampStatus": 1, "RedStopLampState": 0,
                   "MalfunctionIndicatorLampStatus": 1, "DTC1_SPN": 190, "DTC1_FMI": 2,
                   "DTC1_OccurrenceCount": 1 + k // 50, "DTC2_SPN": 524000, "DTC2_FMI": 31,
                   "DTC2_OccurrenceCount": 126}
            send("DM1", 0x00, dtc)
            send("DM1", 0x03, dict(dtc, DTC1_SPN=91, AmberWarningLampStatus=0))
            # One DTC: 8 bytes, a single frame.
            send("DM1", 0x0B, dict(dtc, DTC1_SPN=597, DTC1_FMI=9), length=8)
        k += 1
        time.sleep(0.02)
    time.sleep(0.5)

    def tp(pf, sa, da, data):
        # A transport protocol frame at priority 7: TP.CM (PF 0xEC) or TP.DT (0xEB).
        raw.send(can.Message(arbitration_id=(7 << 26) | (pf << 16) | (da << 8) | sa, data=data,
                             is_extended_id=True))

    def cm(sa, da, data):
        tp(0xEC, sa, da, data)

    def dt(sa, da, data):
        tp(0xEB, sa, da, data)

    def idle(n, rpm):
        # EEC1 every 20 ms at idle, so the bus goes on while a transfer waits.
        for _ in range(n):
            send("EEC1", 0x00, {"EngineSpeed": rpm, "ActualEnginePercentTorque": 0, "EngineTorqueMode": 0,
                                "SourceAddressOfControllingDevice": 0})
            time.sleep(0.02)

    # A broadcast DM1 from 0x17 that stops after its first packet: J1939-21's T1 (750 ms)
    # runs out while EEC1 goes on.
    cm(0x17, 0xFF, bytes([32, 10, 0, 2, 0xFF, 0xCA, 0xFE, 0x00]))
    time.sleep(0.05)
    dt(0x17, 0xFF, bytes([1, 0, 0xFF, 1, 2, 3, 4, 5]))
    idle(50, 700)
    # 0x2E asks to send 20 bytes of 0xEF00 to the rig PC, then aborts (reason 2, resources).
    cm(0x2E, 0xF9, bytes([16, 20, 0, 3, 3, 0x00, 0xEF, 0x00]))
    time.sleep(0.1)
    cm(0x2E, 0xF9, bytes([255, 2, 0xFF, 0xFF, 0xFF, 0x00, 0xEF, 0x00]))
    idle(10, 650)
    time.sleep(0.5)

    vehicle.disconnect()
    rig_pc.disconnect()
    stop.set()
    th.join()
    raw.shutdown()
    listener.shutdown()

    frames.sort(key=lambda m: m.timestamp)
    with open(log_path, "w") as f:
        writer = can.CanutilsLogWriter(f, channel="can0")
        for m in frames:
            m.channel = "can0"
            writer.on_message_received(m)
        writer.stop()

    expected = {}
    for timestamp, pgn, sa, data in sorted(received, key=lambda r: r[0]):
        m = by_pgn.get(pgn)
        if m is None:
            continue
        values = m.decode(data, decode_choices=False, allow_truncated=True)
        expected.setdefault(f"{m.name}@0x{sa:02X}", []).append([time_ns(timestamp), values])
    json.dump({"expected": expected, "frames": len(frames)}, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
