#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpora into fuzz/corpus/TARGET/ (checked in; run again after a
wire-format change): valid link frames and PIL requests (the framing and payload layouts of
hal/src/link.rs and firmware/src/pil.rs), planner and QP inputs, and the checked-in URDF,
plant.toml and campaign specs for the loaders. The fuzzer adds what it finds to the same
directories; only these seeds are checked in."""
import pathlib
import struct

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"
SENSOR, LOADS, PLAN_BENCH, STATS = 0x01, 0x02, 0x03, 0x04


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), as firmware::link::crc16."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def frame(kind: int, seq: int, payload: bytes) -> bytes:
    body = struct.pack("<BHH", kind, seq, len(payload)) + payload
    return b"\xa5\x5a" + body + struct.pack("<H", crc16(body))


def sensor_payload(seq: int, fz: float = 470.0) -> bytes:
    """A standing robot's frame: joints at zero, upright IMU, each foot carrying half the weight."""
    p = struct.pack("<BIQ", 0, seq, seq * 2500)
    p += struct.pack("<15f", *([0.0] * 15))  # joint angles
    p += struct.pack("<15f", *([0.0] * 15))  # loads
    p += struct.pack("<4f", 1.0, 0.0, 0.0, 0.0)  # orientation wxyz
    p += struct.pack("<3f", 0.0, 0.0, 0.0)  # rate
    p += struct.pack("<3f", 0.0, 0.0, 9.81)  # specific force
    for _ in range(2):
        p += struct.pack("<6f", 0.0, 0.0, fz, 0.0, 0.0, 0.0)
    return p


def loads_payload(seq: int) -> bytes:
    return struct.pack("<BI", 0, seq) + struct.pack("<15i", *range(-7, 8))


def plan_payload(vx: float) -> bytes:
    p = struct.pack("<BB", 0, 1)
    p += struct.pack("<4d", 0.0, vx, 0.0, 0.0) + struct.pack("<4d", 0.0, 0.0, 0.0, 0.0)
    p += struct.pack("<2d", 0.0, 0.1) + struct.pack("<2d", 0.0, -0.1)
    p += struct.pack("<B", 1) + struct.pack("<2d", 0.3, -0.1)
    p += struct.pack("<BB", 1, 0) + struct.pack("<d", 0.0)  # mode Step, region Side, elapsed
    return p


def record(kind: int, seq: int, payload: bytes) -> bytes:
    """One request of the pil_server target's framed mode: kind, seq, one-byte length, payload."""
    assert len(payload) < 256
    return struct.pack("<BHB", kind, seq, len(payload)) + payload


def write(target: str, name: str, data: bytes) -> None:
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def main() -> None:
    # link_decoder: one frame of each request kind, two frames back to back, garbage then a frame.
    write("link_decoder", "sensor", frame(SENSOR, 0, sensor_payload(0)))
    write("link_decoder", "loads", frame(LOADS, 1, loads_payload(1)))
    write("link_decoder", "two", frame(STATS, 2, b"") + frame(LOADS, 3, loads_payload(3)))
    write("link_decoder", "resync", b"\xa5\x00\x5a\xa5" + frame(STATS, 4, b""))
    # pil_server: raw mode (first byte even) and framed records (first byte odd).
    raw = b"".join(
        frame(SENSOR, k, sensor_payload(k)) if k % 2 == 0 else frame(LOADS, k, loads_payload(k))
        for k in range(6)
    )
    write("pil_server", "raw_ticks", b"\x00" + raw)
    ticks = b"".join(record(SENSOR, k, sensor_payload(k)) for k in range(8))
    write("pil_server", "framed_balance", b"\x01" + ticks + record(STATS, 8, b""))
    servo = b"".join(record(LOADS, k, loads_payload(k)) for k in range(8))
    write("pil_server", "framed_servo", b"\x01" + servo)
    write("pil_server", "framed_plan", b"\x01" + record(PLAN_BENCH, 0, plan_payload(0.6)))
    # planner: selector bytes ≥ 32 take the one-byte bounded form of each value.
    write("planner", "standing", bytes([200, 128] * 8 + [200, 128] * 6 + [0, 0] + [200, 128] * 1))
    write("planner", "step", bytes([200, 128, 200, 180] * 12 + [1, 1]))
    # qp: bounded data, and data with raw f64 bit patterns.
    write("qp", "bounded", bytes([255] + list(range(0, 250, 5))))
    write("qp", "wild", bytes([0] + [0x7F, 0xF0] * 40))
    # Loaders: the checked-in files.
    write("urdf", "primus.urdf", (ROOT / "codegen/robot/primus.urdf").read_bytes())
    write("plant_config", "plant.toml", (ROOT / "codegen/robot/plant.toml").read_bytes())
    for spec in sorted((ROOT / "tests/campaigns").glob("*.toml")):
        write("campaign_spec", spec.name, spec.read_bytes())


if __name__ == "__main__":
    main()
