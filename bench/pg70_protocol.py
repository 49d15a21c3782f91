"""PG70 over SMP: command round trip, frame rate and behaviour under corrupted bytes.

The driver (remodel_grasp.pg70.driver.PG70Driver) talks through pyserial to the
virtual PG70 (sim_serial.virtual_pg70) served on a real pseudo-terminal, as
pg70_node does. Measured:

* round trip of GET_STATE (position, velocity, current) and of MOVE_POS, median
  and p99, on a clean line; frames per second (requests plus replies);
* with --corrupt-prob of every byte the module sends flipped (default 1 %):
  the fingers are parked at several openings and each is read --reads times;
  every state the driver returns is compared with the module's true state.
  A corrupt reply that the driver accepted would show as a wrong state.

A pseudo-terminal has no baud rate, so the times are of the software path; the
summary also gives what the same bytes take on a real 9600-baud line.

Prints a summary, then one JSON line.   python bench/pg70_protocol.py [--reads 400]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from remodel_common.progress import ProgressBar
from remodel_common.ros_cli import wait_until
from remodel_common.serial_transport import open_serial_port
from remodel_grasp.errors import GripperTimeoutError
from remodel_grasp.pg70 import smp
from remodel_grasp.pg70.driver import STATE_ALL, PG70Driver
from sim_serial.pg70_physics import PG70Physics
from sim_serial.virtual_pg70 import VirtualPG70

STATE_REQUEST_BYTES = len(smp.get_state_request(12, 0.0, STATE_ALL))
STATE_REPLY_BYTES = 4 + 12 + 2 + 2  # header, id, D-len, cmd; three floats; status, error; CRC


def percentile_ms(samples: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(samples) * 1e3, q))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--roundtrips", type=int, default=3000, help="clean GET_STATE round trips to time")
    parser.add_argument("--reads", type=int, default=400, help="reads per parked opening under corruption")
    parser.add_argument("--corrupt-prob", type=float, default=0.01, help="probability that a sent byte is flipped")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        port = str(Path(tmp) / "ttyUSB1")
        device = VirtualPG70(port, physics=PG70Physics(position_mm=60.0, target_mm=60.0))
        device.start()
        driver = PG70Driver(open_serial_port(port, 9600), time.monotonic)
        try:
            driver.reference()
            assert wait_until(lambda: driver.read_state().status & smp.Status.REFERENCED, 10.0)

            state_times: list[float] = []
            bar = ProgressBar("pg70_protocol", args.roundtrips + 200 + 4 * args.reads)
            t_start = time.perf_counter()
            for k in range(args.roundtrips):
                t0 = time.perf_counter()
                driver.read_state(STATE_ALL)
                state_times.append(time.perf_counter() - t0)
                if k % 100 == 0:  # drawn between round trips, outside the timed calls
                    bar.update(k, "state round trips")
            elapsed = time.perf_counter() - t_start
            frames_per_s = 2 * args.roundtrips / elapsed
            move_times: list[float] = []
            for k in range(200):
                t0 = time.perf_counter()
                driver.move_position(30.0 + (k % 2) * 5.0, 80.0, 320.0)
                move_times.append(time.perf_counter() - t0)
            bar.update(args.roundtrips + 200, "moves done; reads under corruption")
            driver.stop()

            # Corruption: park at several openings, read each many times, compare with the truth.
            sent_before, corrupted_before = device.stats.requests, device.messages_corrupted
            crc_before = driver.decoder.stats.crc_errors
            accepted = wrong = timeouts = 0
            for stage, opening in enumerate((10.0, 22.5, 47.25, 65.0)):
                bar.update(args.roundtrips + 200 + stage * args.reads, f"reads at {opening} mm")
                device.faults.corrupt_byte_prob = 0.0
                driver.move_position(opening, 80.0, 320.0)
                assert wait_until(lambda: driver.read_state().status & smp.Status.POSITION_REACHED, 5.0)
                truth = driver.read_state(STATE_ALL)
                device.faults.corrupt_byte_prob = args.corrupt_prob
                for _ in range(args.reads):
                    try:
                        state = driver.read_state(STATE_ALL)
                    except GripperTimeoutError:
                        timeouts += 1
                        continue
                    accepted += 1
                    wrong += state != truth
            device.faults.corrupt_byte_prob = 0.0
            bar.update(args.roundtrips + 200 + 4 * args.reads)
            corrupt_replies = device.messages_corrupted - corrupted_before
            replies_sent = device.stats.requests - sent_before
            crc_errors = driver.decoder.stats.crc_errors - crc_before
        finally:
            driver.close()
            device.stop()

    line_s = (STATE_REQUEST_BYTES + STATE_REPLY_BYTES) * 10 / 9600  # 8N1: ten bit times a byte
    figures = {
        "roundtrip_ms_median": round(percentile_ms(state_times, 50), 4),
        "roundtrip_ms_p99": round(percentile_ms(state_times, 99), 4),
        "move_roundtrip_ms_median": round(percentile_ms(move_times, 50), 4),
        "frames_per_s": round(frames_per_s, 1),
        "roundtrip_ms_at_9600_baud_wire_only": round(line_s * 1e3, 2),
        "corrupt_byte_prob": args.corrupt_prob,
        "replies_sent_under_corruption": replies_sent,
        "corrupt_replies": corrupt_replies,
        "corrupt_detected": corrupt_replies - wrong,
        "crc_errors_counted": crc_errors,
        "states_accepted": accepted,
        "reads_failed_after_retries": timeouts,
        "wrong_states_published": wrong,
        "machine": f"{platform.machine()} {platform.processor() or ''} {platform.python_version()}".strip(),
    }
    print("PG70 over SMP, driver <-> virtual module on a pty")
    print(f"  GET_STATE round trip: median {figures['roundtrip_ms_median']} ms, p99 {figures['roundtrip_ms_p99']} ms")
    print(f"  MOVE_POS round trip:  median {figures['move_roundtrip_ms_median']} ms;  {frames_per_s:.0f} frames/s")
    print(f"  (the same GET_STATE bytes take {line_s * 1e3:.1f} ms on a 9600-baud line)")
    print(
        f"  {args.corrupt_prob:.1%} of bytes flipped: {corrupt_replies} of {replies_sent} replies corrupt, "
        f"{crc_errors} CRC/length errors counted, {accepted} states accepted, {wrong} wrong, "
        f"{timeouts} reads failed after {driver.retries} resends"
    )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
