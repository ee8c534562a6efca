"""Ingest benchmark: `lfdpipe ingest` against raw mcap iteration and generic ROS 2 decoding.

The same recording for all three: 60 s of a lab rig, 100 Hz EE pose, 100 Hz EE wrench,
three objects tracked at 1 kHz (≈ 192 k messages), zstd chunks. Reported: messages/s and
MB/s (file bytes) and the ratio to raw iteration, which reads every message record but
decodes nothing — the floor that a reader built on mcap's per-message iterator cannot beat.

Run: ``python -m bench.ingest_bench --out reports/bench/ingest.md``.
"""

from __future__ import annotations

import argparse
import tempfile
import textwrap
from pathlib import Path

import numpy as np

from bench.common import best_of, machine, table, write_pipeline_file, write_report

OBJECTS = ("grater", "bowl", "board")
DURATION_S = 60.0


def write_bench_recording(path: Path) -> int:
    """The benchmark recording; returns its message count."""
    from lfdpipe.ros2.writer import Ros2McapWriter

    rng = np.random.default_rng(0)
    epoch = 1_700_000_000_000_000_000
    t100 = np.arange(0, DURATION_S, 0.01)
    t1k = np.arange(0, DURATION_S, 0.001)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (t1k.size, 1))
    streams = [(t100, "pose", "/lwr/ee_pose"), (t100, "wrench", "/lwr/ee_wrench")]
    streams += [(t1k, "pose", f"/optitrack/{o}") for o in OBJECTS]
    events = sorted((float(t), k, kind, topic) for k, (ts, kind, topic) in enumerate(streams) for t in ts)
    pos = rng.normal(size=(len(events), 3))
    with Ros2McapWriter(path) as w:
        for i, (t, _k, kind, topic) in enumerate(events):
            stamp = epoch + int(round(t * 1e9))
            if kind == "pose":
                w.write_pose(topic, stamp, pos[i], quat[0])
            else:
                w.write_wrench(topic, stamp, pos[i], pos[i])
    return len(events)


def raw_iteration(path: Path) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return sum(1 for _ in make_reader(fh).iter_messages())


def generic_decoding(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n = 0
    with open(path, "rb") as fh:
        for _schema, _channel, _message, ros_msg in make_reader(
                fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            n += ros_msg is not None
    return n


def bench_config(tmp: Path):
    from lfdpipe.config import load_config

    body = textwrap.dedent("""
        [ingest]
        rate_hz = 100
        [ingest.ee]
        pose_topic = "/lwr/ee_pose"
        wrench_topic = "/lwr/ee_wrench"
    """) + "".join(f'[ingest.objects.{o}]\ntopic = "/optitrack/{o}"\n' for o in OBJECTS)
    return load_config(write_pipeline_file(tmp, "bench", body, raw=tmp)).ingest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="reports/bench/ingest.md")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    from lfdpipe.ingest import ingest_file
    from lfdpipe.ros2.scan import scan_mcap

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        path = tmp / "bench.mcap"
        n_msgs = write_bench_recording(path)
        size_mb = path.stat().st_size / 1e6
        cfg = bench_config(tmp)
        topics = {"/lwr/ee_pose", "/lwr/ee_wrench", *(f"/optitrack/{o}" for o in OBJECTS)}
        cases = [
            ("mcap raw iteration (no decoding) — reference", lambda: raw_iteration(path)),
            ("mcap-ros2-support generic decoding", lambda: generic_decoding(path)),
            ("lfdpipe chunk scan only (payloads collected, not decoded)", lambda: scan_mcap(path, topics)),
            ("lfdpipe ingest_file (scan + bulk CDR decode + resample to 100 Hz)",
             lambda: ingest_file(path, cfg)),
        ]
        rows, ref = [], None
        for name, fn in cases:
            t_min, t_med = best_of(fn, args.repeat)
            ref = ref or t_min
            rows.append([name, f"{t_min:.3f}", f"{t_med:.3f}", f"{n_msgs / t_min / 1e3:,.0f} k",
                         f"{size_mb / t_min:,.1f}", f"{ref / t_min:.2f}×"])
        demo_rate = DURATION_S / float(rows[-1][1])

    text = "\n\n".join([
        "# Ingest benchmark",
        machine(["mcap", "mcap-ros2-support", "numpy", "scipy"]),
        f"One recording: {DURATION_S:.0f} s, {n_msgs:,} messages (100 Hz EE pose and wrench, "
        f"{len(OBJECTS)} objects at 1 kHz), {size_mb:.1f} MB, zstd chunks. Best and median of "
        f"{args.repeat} runs; rates from the best run.",
        table(["reader", "best (s)", "median (s)", "messages/s", "MB/s", "speed vs raw iteration"], rows),
        f"lfdpipe ingests {demo_rate:,.0f} s of recording per second of wall-clock time on one core. "
        "The scan walks decompressed chunks with `struct` and keeps only the configured topics' "
        "payloads; fixed-layout messages are then decoded in bulk with numpy, so no Python object "
        "is built per message.",
    ]) + "\n"
    write_report(args.out, text)


if __name__ == "__main__":
    main()
