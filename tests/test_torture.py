"""The torture suite: bad input and faults over every command, each with its exact outcome.

Every case runs a CLI command in-process in a directory of its own holding the base files
(a grasp at x_c = 200 mm as log CSV, raw CSV, Parquet and MCAP, a free motion, a
calibration table, a config), and asserts

* the exit status and the key words of the last line of output (or of the warning);
* no traceback (unless the case asks ``--debug`` for one);
* no file of the directory changed, appeared or vanished, except those the case names as
  its outputs (temporary files left behind count as changes);
* for a case that prints numbers, that they are right (never a plausible wrong number).

The case → outcome table is ``docs/torture.md``; the test fails when it is out of date.
Regenerate it with ``python -m tests.test_torture``.
"""

from __future__ import annotations

import fcntl
import hashlib
import math
import os
import re
import shlex
import shutil
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from beaksense.calibration import synthetic_calibration_table
from beaksense.cli.main import cli
from beaksense.config import SensorConfig
from beaksense.io.formats import write_recording
from beaksense.io.logs import MAX_ROW_CHARS
from beaksense.recording import Recording
from beaksense.synthetic import synthetic_free_motion, synthetic_grasp

DOC = Path(__file__).resolve().parent.parent / "docs" / "torture.md"
CFG = SensorConfig()
X_C_M = 0.200
_LOCKS: list[int] = []  # descriptors held locked by a case (the "other recorder")


@dataclass
class Case:
    """One hostile input and what must come of it.

    ``args`` is the command line with ``{d}`` for the case's directory. ``words`` must all
    appear in the output (case-insensitive). ``number``: the estimate must find exactly one
    valid contact at x_c = 200 mm (±1 mm); ``no_valid``: it must print no valid estimate. ``writes``: files the case may create or change.
    """

    name: str
    args: str
    code: int
    words: tuple[str, ...] = ()
    setup: Callable[[Path], None] | None = None
    writes: tuple[str, ...] = ()
    stdin: bytes | str | None = None
    number: bool = False
    traceback: bool = False
    absent: tuple[str, ...] = ()
    no_valid: bool = False
    keeps: tuple[tuple[str, str], ...] = ()  # (file, text it must still contain afterwards)


# --- base files and edits ------------------------------------------------------------------


def _grasp() -> Recording:
    return synthetic_grasp(CFG, X_C_M, noise_nm=1e-4, seed=3).recording


def _write_base(d: Path) -> None:
    rec = _grasp()
    write_recording(rec, d / "grasp.csv", comments=["a grasp at 200 mm"])
    write_recording(rec, d / "grasp.parquet")
    write_recording(rec, d / "grasp.mcap")
    write_recording(rec, d / "raw.csv", fmt="raw-csv")
    write_recording(synthetic_free_motion(CFG, noise_nm=5e-4, seed=1), d / "free.csv")
    table = synthetic_calibration_table(CFG, (2e-5, 3e-5), (2048.0, 1990.0), noise_units=0.5)
    _write_table(d / "cal.csv", table)
    (d / "cfg.toml").write_text("# my sensor\n[beam]\n\n[gauges]\n\n[estimator]\n")


def _doubled_gain_free_motion(d: Path) -> None:
    """Setup: ``gain.csv``, the base free motion with gauge 1's readings doubled."""
    rec = synthetic_free_motion(CFG, noise_nm=5e-4, seed=1)
    rec.gamma1 = 2.0 * rec.gamma1
    write_recording(rec, d / "gain.csv")


def _doubled_gain_live(d: Path) -> None:
    """Setup: a board at ``tty`` (an emulated pty, 10× real time) that plays the free
    motion of ``_doubled_gain_free_motion`` once a reader opens it."""
    from beaksense.io.emulator import emulate

    rec = synthetic_free_motion(CFG, noise_nm=5e-4, seed=1)
    rec.gamma1 = 2.0 * rec.gamma1

    def play() -> None:
        emulate(CFG, rec, d / "tty", speed=10.0, connect_timeout_s=30.0, drain_s=0.2)

    threading.Thread(target=play, daemon=True).start()
    for _ in range(500):  # the link is there before the reader looks for it
        if (d / "tty").is_symlink():
            break
        time.sleep(0.01)


def _live_stream(kind: str):
    """Setup: a board at ``tty`` (a pty) that sends the torture grasp (impact 1.745 s)
    once a reader opens it, with one fault of ``kind``: ``crc16`` — protocol v2, and
    sample 40 (free motion) replaced by a forged line, gauge 1 +0.3 N·m with θl's last
    digits chosen so that its CRC-16 is the genuine line's; ``clock`` — the board's clock
    steps back 0.5 s half-way while ``seq`` counts on; ``wrap`` — a 12-bit ``seq``
    (declared) that wraps 100 samples in."""
    import binascii

    from beaksense.io import protocol as proto
    from beaksense.io.emulator import PtyDevice, board_fields
    from beaksense.io.rawcsv import si_to_raw

    def setup(d: Path) -> None:
        rec = _grasp()
        fields = board_fields(CFG, rec)
        n = len(fields)
        step_us = round(CFG.estimator.sample_period_s * 1e6)
        seq, t_us = list(range(n)), [1_000_000 + k * step_us for k in range(n)]
        declared: dict[str, int] = {}
        if kind == "clock":
            t_us = [t - 500_000 if k >= n // 2 else t for k, t in enumerate(t_us)]
        if kind == "wrap":
            declared = {"seq_bits": 12}
            seq = [(4096 - 100 + k) % 4096 for k in range(n)]
        version = 2 if kind == "crc16" else 3
        lines = [proto.encode_boot("torture", version, proto.Declarations(**declared))]
        lines += [
            proto.encode_sample(seq[k], t_us[k], *f, version=version) for k, f in enumerate(fields)
        ]
        if kind == "crc16":
            k = 40
            f1, f2, enc, tl = fields[k]
            target = proto.crc16(f"S,{seq[k]},{t_us[k]},{f1},{f2},{enc},{tl}".encode())
            r1 = si_to_raw(CFG.calibration, rec.gamma1[k] + 0.3, rec.gamma2[k], rec.theta_m[k])[0]
            prefix = f"S,{seq[k]},{t_us[k]},{float(r1)!r},{f2},{enc},{tl}"
            prefix += "" if "." in tl else "."
            forged = next(
                f"{prefix}{j:06d}"
                for j in range(10**6)
                if binascii.crc_hqx(f"{prefix}{j:06d}".encode(), 0xFFFF) == target
            )
            lines[1 + k] = forged.encode() + b"*%04X\n" % target

        def serve() -> None:
            dev = PtyDevice(d / "tty")
            try:
                if dev.wait_for_reader(30.0):
                    for line in lines:
                        dev.write(line)
                time.sleep(0.5)
            finally:
                dev.close()

        threading.Thread(target=serve, daemon=True).start()
        for _ in range(500):  # the link is there before the reader looks for it
            if (d / "tty").is_symlink():
                break
            time.sleep(0.01)

    return setup


def _write_table(path: Path, table: dict[str, np.ndarray]) -> None:
    names = ["position_m", "mass_kg", "gauge1_raw", "gauge2_raw"]
    rows = [",".join(names)] + [
        ",".join(repr(float(table[n][i])) for n in names) for i in range(table["mass_kg"].size)
    ]
    path.write_text("\n".join(rows) + "\n")


def _edit(column: str, fn: Callable[[np.ndarray], np.ndarray], name: str = "bad.csv"):
    """Setup: ``name`` is grasp.csv with one column changed by ``fn``."""

    def setup(d: Path) -> None:
        rec = _grasp()
        cols = rec.columns()
        cols[column] = fn(np.array(cols[column], dtype=float))
        rec2 = Recording.from_arrays(
            cols["t"], cols["gamma1"], cols["gamma2"], cols["theta_m"], cols["theta_l"]
        )
        write_recording(rec2, d / name)

    return setup


def _spike(value: float) -> Callable[[np.ndarray], np.ndarray]:
    def fn(g: np.ndarray) -> np.ndarray:
        g = g.copy()
        g[40] += value  # 0.2 s, long before the contact at 0.75 s
        return g

    return fn


def _one_sample(index: int, value: float) -> Callable[[np.ndarray], np.ndarray]:
    def fn(g: np.ndarray) -> np.ndarray:
        g = g.copy()
        g[index] += value
        return g

    return fn


#: A configuration of the prototype with the paper's estimator.
_PAPER = '[estimator]\nmethod = "paper"\n'


def _both(*setups: Callable[[Path], None]) -> Callable[[Path], None]:
    """Setup: each of ``setups`` in turn."""

    def setup(d: Path) -> None:
        for one in setups:
            one(d)

    return setup


def _text(name: str, text: str | bytes):
    def setup(d: Path) -> None:
        p = d / name
        p.write_bytes(text.encode() if isinstance(text, str) else text)

    return setup


def _replace_line(src: str, line_no: int, new: str, name: str = "bad.csv"):
    """Setup: ``name`` is ``src`` with line ``line_no`` (1-based) replaced."""

    def setup(d: Path) -> None:
        lines = (d / src).read_text().splitlines()
        lines[line_no - 1] = new
        (d / name).write_text("\n".join(lines) + "\n")

    return setup


def _cell(line_no: int, col: int, value: str, src: str = "grasp.csv", name: str = "bad.csv"):
    """Setup: one cell of ``src`` replaced (line 1-based, comment line included)."""

    def setup(d: Path) -> None:
        lines = (d / src).read_text().splitlines()
        cells = lines[line_no - 1].split(",")
        cells[col] = value
        lines[line_no - 1] = ",".join(cells)
        (d / name).write_text("\n".join(lines) + "\n", encoding="utf-8")

    return setup


def _truncate(src: str, fraction: float, name: str):
    def setup(d: Path) -> None:
        data = (d / src).read_bytes()
        (d / name).write_bytes(data[: int(len(data) * fraction)])

    return setup


def _truncate_plain_mcap(fraction: float, name: str):
    """Setup: the grasp as an uncompressed MCAP, cut at ``fraction`` of its size.

    Uncompressed, the file's layout depends only on the number of messages and their
    fields, not on the last bits of the samples nor on the compressor's version, so the
    byte offset in the warning is the same on every machine (a golden holds no
    compressed offsets)."""

    def setup(d: Path) -> None:
        from beaksense.io.mcap_io import McapRecordingWriter

        rec = _grasp()
        src = d / f"plain-{name}"
        writer = McapRecordingWriter(src, [], rec.source, CFG, chunk_size=16384, compression="none")
        for row in zip(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l, strict=True):
            writer.write_sample(*(float(v) for v in row))
        writer.close()
        data = src.read_bytes()
        (d / name).write_bytes(data[: int(len(data) * fraction)])

    return setup


def _parquet_time(kind: str):
    def setup(d: Path) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        rec = _grasp()
        ms = np.round(rec.t * 1000).astype(np.int64)
        t = pa.array(ms) if kind == "int" else pa.array(ms, type=pa.timestamp("ms"))
        table = pa.table(
            {
                "t": t,
                "gamma1": rec.gamma1,
                "gamma2": rec.gamma2,
                "theta_m": rec.theta_m,
                "theta_l": rec.theta_l,
            }
        )
        pq.write_table(table, d / "ms.parquet")

    return setup


def _table(fn: Callable[[dict[str, np.ndarray]], None]):
    def setup(d: Path) -> None:
        table = synthetic_calibration_table(CFG, (2e-5, 3e-5), (2048.0, 1990.0))
        fn(table)
        _write_table(d / "badcal.csv", table)

    return setup


def _grams(t: dict[str, np.ndarray]) -> None:
    t["mass_kg"] = t["mass_kg"] * 1000.0


def _negative(t: dict[str, np.ndarray]) -> None:
    t["mass_kg"] = t["mass_kg"].copy()
    t["mass_kg"][3] = -0.02


def _off_beam(t: dict[str, np.ndarray]) -> None:
    t["position_m"] = t["position_m"] * 10.0


def _config(text: str | bytes, name: str = "bad.toml"):
    return _text(name, text)


def _fifo(d: Path) -> None:
    os.mkfifo(d / "pipe.csv")
    data = (d / "grasp.csv").read_bytes()

    def feed() -> None:
        with open(d / "pipe.csv", "wb") as f:
            f.write(data)

    threading.Thread(target=feed, daemon=True).start()


def _lock(d: Path) -> None:
    p = d / "rec.csv"
    p.write_text("# another recorder's data\n")
    fd = os.open(p, os.O_WRONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    _LOCKS.append(fd)


def _links(d: Path) -> None:
    (d / "sym.mcap").symlink_to(d / "grasp.mcap")
    os.link(d / "grasp.mcap", d / "hard.mcap")
    (d / "sym.csv").symlink_to(d / "grasp.csv")


def _mkdirs(d: Path) -> None:
    (d / "full").mkdir()
    (d / "full" / "report.md").write_text("an earlier report\n")
    (d / "adir").mkdir()
    (d / "afile").write_text("not a directory\n")
    (d / "other").write_text("keep me\n")
    (d / "dangling").symlink_to(d / "other")


def _stdin(name: str) -> Callable[[Path], bytes]:
    return lambda d: (d / name).read_bytes()


def _jitter(t: np.ndarray) -> np.ndarray:
    rng = np.random.default_rng(0)
    return t + rng.uniform(-0.004, 0.004, t.size) * CFG.estimator.sample_period_s


def _row_too_long(d: Path) -> None:
    lines = (d / "grasp.csv").read_text().splitlines()
    lines[100] = lines[100] + "," + "1" * (2 * MAX_ROW_CHARS)
    (d / "long.csv").write_text("\n".join(lines) + "\n")


def _deep_sidecar(d: Path) -> None:
    """A copy of the grasp whose sidecar nests an array 10 000 deep."""
    shutil.copy(d / "grasp.csv", d / "n.csv")
    (d / "n.csv.toml").write_text("a = " + "[" * 10_000 + "]" * 10_000, encoding="utf-8")


def _nan_gauge(d: Path) -> None:
    _edit("gamma1", lambda g: np.full_like(g, np.nan), "nan.csv")(d)


def _shadowing_mcap(d: Path) -> None:
    """An MCAP of another writer whose metadata names an extra ``gamma1`` (beaksense's
    writers refuse it, so its check is switched off to make the file)."""
    from unittest import mock

    from beaksense.io import mcap_writer

    rec = _grasp()
    rec.extras["gamma1"] = rec.gamma1 * 2.0
    with mock.patch.object(mcap_writer, "check_extra_names", lambda *args: None):
        write_recording(rec, d / "shadow.mcap")


def _text_extras_mcap(d: Path) -> None:
    from tests.test_api_array_types import write_text_extras_mcap

    write_text_extras_mcap(d / "text.mcap", _grasp())


def _old_mac(d: Path) -> None:
    """The grasp with old-Mac line ends (a lone CR)."""
    (d / "mac.csv").write_bytes((d / "grasp.csv").read_bytes().replace(b"\n", b"\r"))


def _big_seq(d: Path) -> None:
    """The grasp with a 64-bit ``seq`` column from 2^53 + 1 (odd: float64 rounds each)."""
    lines = (d / "grasp.csv").read_text().splitlines()
    rows = [lines[0] + ",seq"] + [f"{r},{2**53 + 1 + 2 * i}" for i, r in enumerate(lines[1:])]
    (d / "seq.csv").write_text("\n".join(rows) + "\n")


DEG = 180.0 / math.pi
CASES: list[Case] = [
    # --- outputs that could destroy data ---------------------------------------------------
    Case("out-is-input-csv", "estimate {d}/grasp.csv --out {d}/grasp.csv", 1, ("'.csv' is not",)),
    Case("out-is-input-mcap", "estimate {d}/grasp.mcap --out {d}/grasp.mcap", 1, ("is the input",)),
    Case(
        "samples-is-input-csv",
        "estimate {d}/grasp.csv --samples {d}/grasp.csv",
        1,
        ("is the input",),
    ),
    Case(
        "samples-is-input-parquet",
        "estimate {d}/grasp.parquet --samples {d}/grasp.parquet",
        1,
        ("is the input",),
    ),
    Case(
        "out-is-input-via-symlink",
        "estimate {d}/grasp.mcap --out {d}/sym.mcap --force",
        1,
        ("is the input",),
        setup=_links,
    ),
    Case(
        "out-is-input-via-hardlink",
        "estimate {d}/grasp.mcap --out {d}/hard.mcap --force",
        1,
        ("is the input",),
        setup=_links,
    ),
    Case(
        "input-via-symlink-is-output",
        "estimate {d}/sym.csv --samples {d}/grasp.csv --force",
        1,
        ("is the input",),
        setup=_links,
    ),
    Case(
        "out-exists",
        "estimate {d}/grasp.csv --out {d}/old.mcap",
        1,
        ("exists; add --force",),
        setup=_text("old.mcap", "precious"),
    ),
    Case(
        "out-exists-force",
        "estimate {d}/grasp.csv --out {d}/old.mcap --force",
        0,
        ("MCAP written",),
        setup=_text("old.mcap", "precious"),
        writes=("old.mcap",),
        number=True,
    ),
    Case(
        "out-new",
        "estimate {d}/grasp.csv --out {d}/new.mcap",
        0,
        ("MCAP written",),
        writes=("new.mcap",),
    ),
    Case(
        "samples-csv-new",
        "estimate {d}/grasp.csv --samples {d}/s.csv",
        0,
        ("per-sample outputs written",),
        writes=("s.csv",),
        number=True,
    ),
    Case(
        "samples-parquet-new",
        "estimate {d}/grasp.csv --samples {d}/s.parquet --streaming",
        0,
        ("per-sample outputs written",),
        writes=("s.parquet",),
        number=True,
    ),
    Case(
        "samples-xlsx",
        "estimate {d}/grasp.csv --samples {d}/s.xlsx",
        1,
        ("'.xlsx' is not", "--samples"),
    ),
    Case("samples-no-extension", "estimate {d}/grasp.csv --samples {d}/s", 1, ("no extension",)),
    Case("out-csv-is-not-mcap", "estimate {d}/grasp.csv --out {d}/est.csv", 1, ("use .mcap",)),
    Case(
        "out-parquet-is-not-mcap", "estimate {d}/grasp.csv --out {d}/est.parquet", 1, ("use .mcap",)
    ),
    Case(
        "plot-txt",
        "estimate {d}/grasp.csv --plot {d}/p.txt",
        1,
        ("--plot", "'.txt' is not"),
        absent=("x_c [mm]",),
    ),
    Case("out-missing-dir", "estimate {d}/grasp.csv --out {d}/no/o.mcap", 1, ("does not exist",)),
    Case(
        "out-dir-is-a-file",
        "estimate {d}/grasp.csv --samples {d}/afile/s.csv",
        1,
        ("does not exist",),
        setup=_mkdirs,
    ),
    Case(
        "out-is-a-directory",
        "estimate {d}/grasp.csv --out {d}/adir.mcap",
        2,
        ("is a directory",),
        setup=lambda d: (d / "adir.mcap").mkdir(),
    ),
    Case("out-in-proc", "estimate {d}/grasp.csv --out /proc/beaksense-x.mcap", 1, ("/proc",)),
    Case(
        "out-dangling-exists",
        "estimate {d}/grasp.csv --out {d}/dangling.mcap",
        1,
        ("exists",),
        setup=lambda d: (d / "dangling.mcap").symlink_to(d / "nowhere"),
    ),
    Case("convert-to-itself", "convert {d}/grasp.csv {d}/grasp.csv", 1, ("is the input",)),
    Case(
        "convert-to-itself-force",
        "convert {d}/grasp.csv {d}/grasp.csv --force",
        1,
        ("is the input",),
    ),
    Case(
        "convert-parquet-to-itself",
        "convert {d}/grasp.parquet {d}/grasp.parquet --force",
        1,
        ("is the input",),
    ),
    Case("convert-txt", "convert {d}/grasp.csv {d}/g.txt", 1, ("'.txt' is not", "DST")),
    Case("convert-exists", "convert {d}/grasp.csv {d}/free.csv", 1, ("exists; add --force",)),
    Case(
        "convert-csv-parquet",
        "convert {d}/grasp.csv {d}/c.parquet",
        0,
        ("481 samples",),
        writes=("c.parquet",),
    ),
    Case(
        "convert-csv-mcap",
        "convert {d}/grasp.csv {d}/c.mcap",
        0,
        ("481 samples",),
        writes=("c.mcap",),
    ),
    Case(
        "convert-mcap-csv",
        "convert {d}/grasp.mcap {d}/c.csv",
        0,
        ("481 samples",),
        writes=("c.csv",),
    ),
    Case(
        "convert-raw-to-log",
        "convert {d}/raw.csv {d}/c.csv",
        0,
        ("481 samples", "5 extra"),
        writes=("c.csv",),
    ),
    Case(
        "convert-raw-flag-parquet",
        "convert {d}/grasp.csv {d}/c.parquet --raw",
        1,
        ("--raw", "must end in .csv"),
    ),
    Case(
        "convert-bad-input-keeps-output",
        "convert {d}/bad.csv {d}/free.csv --force",
        1,
        ("bad.csv:50", "is not a number"),
        setup=_cell(50, 1, "x"),
    ),
    Case(
        "convert-stdin",
        "convert - {d}/c.parquet",
        0,
        ("-> ", "481 samples"),
        stdin=_stdin("grasp.csv"),  # type: ignore[arg-type]
        writes=("c.parquet",),
    ),
    Case("simulate-txt", "simulate --contact-mm 200 --out {d}/s.txt", 1, ("'.txt' is not",)),
    Case(
        "simulate-exists",
        "simulate --contact-mm 200 --out {d}/free.csv",
        1,
        ("exists; add --force",),
    ),
    Case("synthesize-exists", "synthesize --out {d}/grasp.csv", 1, ("exists; add --force",)),
    Case(
        "synthesize-mcap",
        "synthesize --contact-mm 200 --out {d}/s.mcap",
        0,
        ("wrote 481",),
        writes=("s.mcap",),
    ),
    Case("synthesize-into-config", "synthesize --out {d}/cfg.toml", 1, ("'.toml' is not",)),
    Case(
        "live-record-parquet",
        "live --port {d}/tty --record {d}/r.parquet",
        1,
        ("'.parquet' is not", "--record"),
    ),
    Case(
        "live-record-exists",
        "live --port {d}/tty --record {d}/free.csv",
        1,
        ("exists; add --force",),
    ),
    Case(
        "live-summary-is-record",
        "live --port {d}/tty --record {d}/r.csv --summary {d}/r.csv",
        1,
        ("--summary", "'.csv' is not"),
    ),
    Case(
        "live-record-is-config", "live --port {d}/tty --record {d}/cfg.toml", 1, ("'.toml' is not",)
    ),
    Case(
        "live-record-locked",
        "live --port {d}/tty --record {d}/rec.csv --force",
        1,
        ("another process is recording",),
        setup=_lock,
    ),
    Case(
        "emulate-pty-regular-file",
        "emulate --pty {d}/grasp.csv",
        1,
        ("not a pseudo-terminal link",),
    ),
    Case(
        "emulate-pty-directory",
        "emulate --pty {d}/adir",
        1,
        ("not a pseudo-terminal link",),
        setup=_mkdirs,
    ),
    Case(
        "emulate-pty-symlink-elsewhere",
        "emulate --pty {d}/dangling",
        1,
        ("not a pseudo-terminal link",),
        setup=_mkdirs,
    ),
    Case("emulate-report-txt", "emulate --pty {d}/tty --report {d}/r.txt", 1, ("'.txt' is not",)),
    Case(
        "emulate-report-is-log",
        "emulate --pty {d}/tty --log {d}/grasp.csv --report {d}/grasp.csv",
        1,
        ("'.csv' is not",),
    ),
    Case(
        "reproduce-out-is-file",
        "reproduce --quick --out {d}/afile",
        2,
        ("is a file",),
        setup=_mkdirs,
    ),
    Case(
        "reproduce-out-not-empty",
        "reproduce --quick --out {d}/full",
        1,
        ("not empty; add --force",),
        setup=_mkdirs,
    ),
    Case("demo-out-not-empty", "demo --out {d}/full", 1, ("not empty",), setup=_mkdirs),
    Case(
        "threshold-write-is-log",
        "calibrate-threshold {d}/free.csv --write {d}/free.csv",
        1,
        ("'.csv' is not",),
    ),
    Case(
        "gauges-write-is-table",
        "calibrate-gauges {d}/cal.csv --write {d}/cal.csv",
        1,
        ("'.csv' is not",),
    ),
    Case(
        "gauges-write-keeps-comments",
        "calibrate-gauges {d}/cal.csv --write {d}/cfg.toml",
        0,
        ("wrote gauge1_gain_nm_per_unit",),
        writes=("cfg.toml",),
        keeps=(("cfg.toml", "# my sensor"), ("cfg.toml", "gauge2_gain_nm_per_unit = 3.0000")),
    ),
    Case(
        "threshold-write-into-bad-toml",
        "calibrate-threshold {d}/free.csv --write {d}/bad.toml",
        1,
        ("bad.toml",),
        setup=_config("[beam\n"),
    ),
    Case("rezero-write-json", "rezero {d}/raw.csv --write {d}/c.json", 1, ("'.json' is not",)),
    # --- plausibility ------------------------------------------------------------------------
    Case(
        "period-log-slower",
        "estimate {d}/bad.csv",
        1,
        ("time step is 0.00666667 s", "sample_period_s = 0.005", "tolerance"),
        setup=_edit("t", lambda t: t * 4 / 3),
    ),
    Case(
        "period-config-slower",
        "estimate {d}/grasp.csv --config {d}/p.toml",
        1,
        ("time step is 0.005 s", "sample_period_s = 0.01"),
        setup=_config("[beam]\n[gauges]\n[estimator]\nsample_period_s = 0.01\n", "p.toml"),
    ),
    Case(
        "period-streaming",
        "estimate {d}/bad.csv --streaming",
        1,
        ("time step", "+33.3%"),
        setup=_edit("t", lambda t: t * 4 / 3),
    ),
    Case(
        "period-jitter-ok",
        "estimate {d}/bad.csv",
        0,
        ("1 contact",),
        setup=_edit("t", _jitter),
        number=True,
    ),
    Case(
        "theta-in-degrees",
        "estimate {d}/bad.csv",
        0,
        ("136 sample(s) with |θm| or |θl| beyond π rad", "degrees"),
        setup=_edit("theta_m", lambda a: a * DEG),
        no_valid=True,
    ),
    Case(
        "theta-l-in-degrees",
        "estimate {d}/bad.csv",
        1,
        ("no usable sample", "degrees"),
        setup=_edit("theta_l", lambda a: a + 45.0),
    ),
    Case(
        "spike-1nm",
        "estimate {d}/bad.csv",
        0,
        ("1 sample(s) beyond [gauges] range_nm",),
        setup=_edit("gamma1", _spike(1.0)),
        number=True,
    ),
    Case(
        "spike-1e6",
        "estimate {d}/bad.csv",
        0,
        ("range_nm = 0.75",),
        setup=_edit("gamma2", _spike(1e6)),
        number=True,
    ),
    Case(
        "spike-1e6-streaming",
        "estimate {d}/bad.csv --streaming",
        0,
        ("range_nm",),
        setup=_edit("gamma1", _spike(-1e6)),
        number=True,
    ),
    Case(
        "range-config-small",
        "estimate {d}/grasp.csv --config {d}/r.toml",
        0,
        ("480 sample(s) beyond [gauges] range_nm = 0.001", "0 contact"),
        no_valid=True,
        setup=_config("[beam]\n[gauges]\nrange_nm = 0.001\n[estimator]\n", "r.toml"),
    ),
    Case(
        "all-nan-gamma1",
        "estimate {d}/nan.csv",
        1,
        ("no usable sample among 481", "NaN"),
        setup=_nan_gauge,
    ),
    Case(
        "all-nan-gamma1-json",
        "estimate {d}/nan.csv --json",
        1,
        ("no usable sample",),
        setup=_nan_gauge,
    ),
    Case(
        "underscore-digits",
        "estimate {d}/bad.csv",
        1,
        ("bad.csv:20", "'1_000' is not a number"),
        setup=_cell(20, 1, "1_000"),
    ),
    Case(
        "arabic-indic-digits",
        "estimate {d}/bad.csv",
        1,
        ("bad.csv:20", "is not a number"),
        setup=_cell(20, 2, "\u0661\u0662"),
    ),
    Case(
        "fullwidth-digits",
        "estimate {d}/bad.csv",
        1,
        ("is not a number",),
        setup=_cell(21, 3, "\uff11"),
    ),
    Case(
        "hex-number",
        "estimate {d}/bad.csv",
        1,
        ("'0x10' is not a number",),
        setup=_cell(22, 1, "0x10"),
    ),
    Case(
        "double-exponent",
        "estimate {d}/bad.csv",
        1,
        ("'1e5e5' is not a number",),
        setup=_cell(22, 2, "1e5e5"),
    ),
    Case("empty-cell", "estimate {d}/bad.csv", 1, ("'' is not a number",), setup=_cell(22, 2, "")),
    Case(
        "spaces-around-number-ok",
        "estimate {d}/bad.csv",
        0,
        ("1 contact",),
        setup=_cell(22, 2, " -0.0081 "),
        number=True,
    ),
    Case(
        "nan-cells-flagged",
        "estimate {d}/bad.csv",
        0,
        ("1 contact",),
        setup=_cell(30, 1, "nan"),
        number=True,
    ),
    Case(
        "raw-underscore",
        "estimate {d}/bad.csv",
        1,
        ("is not a number",),
        setup=_cell(9, 1, "2_048", src="raw.csv"),
    ),
    Case(
        "parquet-int-ms-time",
        "estimate {d}/ms.parquet",
        1,
        ("column 't' has integer type int64", "unit"),
        setup=_parquet_time("int"),
    ),
    Case(
        "parquet-timestamp-time",
        "estimate {d}/ms.parquet",
        1,
        ("timestamp", "float64 seconds"),
        setup=_parquet_time("ts"),
    ),
    Case(
        "threshold-on-a-grasp",
        "calibrate-threshold {d}/grasp.csv",
        1,
        ("shows a contact at t =", "free motion only"),
    ),
    Case(
        "threshold-on-a-grasp-among-free",
        "calibrate-threshold {d}/free.csv {d}/grasp.parquet",
        1,
        ("grasp.parquet", "shows a contact"),
    ),
    Case(
        "threshold-on-free-motion",
        "calibrate-threshold {d}/free.csv",
        0,
        ("impact_threshold_nm =",),
    ),
    Case(
        "gauges-grams",
        "calibrate-gauges {d}/badcal.csv",
        1,
        ("grams", "N·m per kg"),
        setup=_table(_grams),
    ),
    Case(
        "gauges-negative-mass",
        "calibrate-gauges {d}/badcal.csv",
        1,
        ("mass_kg", "negative"),
        setup=_table(_negative),
    ),
    Case(
        "gauges-off-beam",
        "calibrate-gauges {d}/badcal.csv",
        1,
        ("off the beam",),
        setup=_table(_off_beam),
    ),
    Case("gauges-ok", "calibrate-gauges {d}/cal.csv", 0, ("gauge 2: gain = 3.0000",)),
    Case(
        "gauges-underscore",
        "calibrate-gauges {d}/bad.csv",
        1,
        ("'0_1' is not a number",),
        setup=_cell(3, 0, "0_1", src="cal.csv"),
    ),
    # --- option ranges --------------------------------------------------------------------
    Case("threshold-zero", "estimate {d}/grasp.csv --threshold 0", 2, ("--threshold",)),
    Case("threshold-negative", "estimate {d}/grasp.csv --threshold -1", 2, ("--threshold",)),
    Case(
        "threshold-nan",
        "estimate {d}/grasp.csv --threshold nan",
        2,
        ("--threshold", "not a finite number"),
    ),
    Case("threshold-inf", "estimate {d}/grasp.csv --threshold inf", 2, ("--threshold",)),
    Case("threshold-ok", "estimate {d}/grasp.csv --threshold 0.01", 0, ("1 contact",), number=True),
    Case(
        "push-deg-nan",
        "synthesize --push-deg nan --out {d}/s.csv",
        2,
        ("--push-deg", "not a finite number"),
    ),
    Case(
        "push-deg-huge",
        "simulate --contact-mm 200 --push-deg 1e9 --out {d}/s.csv",
        2,
        ("--push-deg",),
    ),
    Case("contact-mm-zero", "synthesize --contact-mm 0 --out {d}/s.csv", 2, ("--contact-mm",)),
    Case("frequencies-factor-0", "frequencies --factor 0", 2, ("--factor",)),
    Case("frequencies-points-1", "frequencies --points 1", 2, ("--points",)),
    Case("emulate-speed-0", "emulate --pty {d}/tty --speed 0", 2, ("--speed",)),
    Case("emulate-speed-inf", "emulate --pty {d}/tty --speed inf", 2, ("--speed",)),
    Case("emulate-seed-negative", "emulate --pty {d}/tty --seed -1", 2, ("--seed",)),
    Case("emulate-noise-negative", "emulate --pty {d}/tty --noise-nm -1", 2, ("--noise-nm",)),
    Case("emulate-bad-fault", "emulate --pty {d}/tty --faults bogus", 2, ("--faults", "bogus")),
    Case("synthesize-seed-negative", "synthesize --seed -1 --out {d}/s.csv", 2, ("--seed",)),
    Case(
        "simulate-hold-1e9",
        "simulate --contact-mm 200 --hold-s 1e9 --out {d}/s.csv",
        2,
        ("--hold-s",),
    ),
    Case(
        "simulate-elements-2",
        "simulate --contact-mm 200 --elements 2 --out {d}/s.csv",
        2,
        ("--elements",),
    ),
    Case(
        "simulate-speed-0", "simulate --contact-mm 200 --speed 0 --out {d}/s.csv", 2, ("--speed",)
    ),
    Case(
        "simulate-step-tiny",
        "simulate --contact-mm 200 --step-ms 1e-300 --out {d}/s.csv",
        2,
        ("--step-ms",),
    ),
    Case(
        "synthesize-noise-huge", "synthesize --noise-nm 1e300 --out {d}/s.csv", 2, ("--noise-nm",)
    ),
    Case(
        "synthesize-seed-huge",
        "synthesize --seed 1" + "0" * 30 + " --out {d}/s.csv",
        2,
        ("--seed",),
    ),
    Case(
        "synthesize-contact-off-beam",
        "synthesize --contact-mm 1e300 --out {d}/s.csv",
        1,
        ("must lie in (0, 0.3]",),
    ),
    Case("frequencies-points-huge", "frequencies --points 1" + "0" * 30, 2, ("--points",)),
    Case(
        "simulate-noise-nan",
        "simulate --contact-mm 200 --noise gauge_noise_std_nm=nan --out {d}/s.csv",
        2,
        ("--noise", "not a finite number"),
    ),
    Case("live-duration-0", "live --port {d}/tty --duration 0", 2, ("--duration",)),
    Case("live-baud-0", "live --port {d}/tty --baud 0", 2, ("--baud",)),
    Case("live-fsync-nan", "live --port {d}/tty --fsync-interval nan", 2, ("--fsync-interval",)),
    Case(
        "threshold-margin-negative",
        "calibrate-threshold {d}/free.csv --margin -1",
        2,
        ("--margin",),
    ),
    # --- configuration files --------------------------------------------------------------
    Case(
        "config-ei-underflow",
        "config show {d}/bad.toml",
        1,
        ("second moment of area", "under- or overflows"),
        setup=_config("[beam]\ndiameter_m = 1e-90\n[gauges]\n[estimator]\n"),
    ),
    Case(
        "config-ei-zero",
        "estimate {d}/grasp.csv --config {d}/bad.toml",
        1,
        ("youngs_modulus_pa = 0.0 must be > 0",),
        setup=_config("[beam]\nyoungs_modulus_pa = 0\n[gauges]\n[estimator]\n"),
    ),
    Case(
        "config-huge-integer",
        "config show {d}/bad.toml",
        1,
        ("too large", "401 digits"),
        setup=_config("[beam]\nlength_m = 1" + "0" * 400 + "\n[gauges]\n[estimator]\n"),
    ),
    Case(
        "config-overflow-float",
        "config show {d}/bad.toml",
        1,
        ("length_m = inf is not finite",),
        setup=_config("[beam]\nlength_m = 1e400\n[gauges]\n[estimator]\n"),
    ),
    Case(
        "config-density-overflow",
        "config show {d}/bad.toml",
        1,
        ("mass_kg = 1e+308 kg", "osmium"),
        setup=_config(
            "[beam]\nmass_kg = 1e308\nlength_m = 1e-10\n[gauges]\nx2_m = 1e-11\n[estimator]\n"
        ),
    ),
    Case(
        "config-nan",
        "config show {d}/bad.toml",
        1,
        ("sample_period_s = nan is not finite",),
        setup=_config("[beam]\n[gauges]\n[estimator]\nsample_period_s = nan\n"),
    ),
    Case(
        "config-not-utf8",
        "config show {d}/bad.toml",
        1,
        ("not UTF-8", "byte 5"),
        setup=_config(b"# caf\xe9\xff\n[beam]\n"),
    ),
    Case(
        "config-bom-accepted",
        "config show {d}/bad.toml",
        0,
        ("[beam]",),
        setup=_config(b"\xef\xbb\xbf[beam]\n[gauges]\n[estimator]\n"),
    ),
    Case(
        "config-range-zero",
        "config show {d}/bad.toml",
        1,
        ("range_nm = 0.0 must be > 0",),
        setup=_config("[beam]\n[gauges]\nrange_nm = 0\n[estimator]\n"),
    ),
    Case(
        "config-range-negative",
        "config show {d}/bad.toml",
        1,
        ("range_nm = -1.0 must be > 0",),
        setup=_config("[beam]\n[gauges]\nrange_nm = -1\n[estimator]\n"),
    ),
    Case("config-is-directory", "config show {d}/adir", 2, ("is a directory",), setup=_mkdirs),
    Case(
        "config-option-is-directory",
        "estimate {d}/grasp.csv --config {d}/adir",
        2,
        ("is a directory",),
        setup=_mkdirs,
    ),
    Case(
        "config-missing",
        "estimate {d}/grasp.csv --config {d}/none.toml",
        1,
        ("configuration file not found",),
    ),
    Case(
        "config-not-toml",
        "config show {d}/bad.toml",
        1,
        ("not valid TOML",),
        setup=_config("beam = [\n"),
    ),
    Case(
        "config-string-value",
        "config show {d}/bad.toml",
        1,
        ("must be a number",),
        setup=_config("[beam]\nlength_m = '0.3'\n[gauges]\n[estimator]\n"),
    ),
    Case(
        "config-unknown-key",
        "config show {d}/bad.toml",
        1,
        ("unknown key 'lenght_m'",),
        setup=_config("[beam]\nlenght_m = 0.3\n[gauges]\n[estimator]\n"),
    ),
    # --- streams and sizes ----------------------------------------------------------------
    Case(
        "stdin-log-csv",
        "estimate -",
        0,
        ("<stdin>", "1 contact"),
        stdin=_stdin("grasp.csv"),
        number=True,
    ),  # type: ignore[arg-type]
    Case(
        "stdin-raw-csv",
        "estimate - --streaming",
        0,
        ("1 contact",),
        stdin=_stdin("raw.csv"),
        number=True,
    ),  # type: ignore[arg-type]
    Case(
        "stdin-parquet",
        "estimate -",
        1,
        ("Parquet cannot be read from a pipe",),
        stdin=_stdin("grasp.parquet"),
    ),  # type: ignore[arg-type]
    Case(
        "stdin-mcap",
        "estimate -",
        1,
        ("MCAP cannot be read from a pipe",),
        stdin=_stdin("grasp.mcap"),
    ),  # type: ignore[arg-type]
    Case("stdin-empty", "estimate -", 1, ("<stdin>: file is empty",), stdin=b""),
    Case(
        "stdin-bad-row",
        "estimate -",
        1,
        ("<stdin>:50", "not a number"),
        stdin=lambda d: (d / "bad.csv").read_bytes(),
        setup=_cell(50, 1, "x"),
    ),  # type: ignore[arg-type]
    Case("fifo-input", "estimate {d}/pipe.csv", 0, ("1 contact",), setup=_fifo, number=True),
    Case(
        "row-too-long",
        "estimate {d}/long.csv",
        1,
        ("long.csv:101", "row longer than 65536"),
        setup=_row_too_long,
    ),
    Case(
        "row-too-long-streaming",
        "estimate {d}/long.csv --streaming",
        1,
        ("long.csv:101", "row longer"),
        setup=_row_too_long,
    ),
    Case(
        "header-too-long",
        "estimate {d}/long.csv",
        1,
        ("long.csv:1", "row longer"),
        setup=_text("long.csv", "t," * MAX_ROW_CHARS + "\n"),
    ),
    Case(
        "binary-garbage",
        "estimate {d}/g.csv",
        1,
        ("not UTF-8",),
        setup=_text("g.csv", bytes(range(128, 256)) * 4),
    ),
    # --- reading errors -------------------------------------------------------------------
    Case("missing-file", "estimate {d}/none.csv", 1, ("no such recording",)),
    Case(
        "input-is-directory",
        "estimate {d}/adir",
        1,
        ("is a directory but not a rosbag2 one",),
        setup=_mkdirs,
    ),
    Case("unknown-extension", "estimate {d}/cfg.toml", 1, ("unknown recording extension '.toml'",)),
    Case("empty-file", "estimate {d}/e.csv", 1, ("file is empty",), setup=_text("e.csv", "")),
    Case(
        "header-only",
        "estimate {d}/e.csv",
        1,
        ("header only",),
        setup=_text("e.csv", "t,gamma1,gamma2,theta_m\n"),
    ),
    Case(
        "duplicate-column",
        "estimate {d}/e.csv",
        1,
        ("duplicated column(s) gamma1",),
        setup=_text("e.csv", "t,gamma1,gamma1,gamma2,theta_m\n0,1,2,3,4\n"),
    ),
    Case(
        "time-not-increasing",
        "estimate {d}/bad.csv",
        1,
        ("bad.csv:40", "not greater"),
        setup=_cell(40, 0, "0.1"),
    ),
    Case(
        "time-nan",
        "estimate {d}/bad.csv",
        1,
        ("bad.csv:40", "not finite"),
        setup=_cell(40, 0, "nan"),
    ),
    Case(
        "field-count",
        "estimate {d}/bad.csv",
        1,
        ("bad.csv:40", "fields"),
        setup=_replace_line("grasp.csv", 40, "0.2,1"),
    ),
    Case(
        "parquet-truncated",
        "estimate {d}/t.parquet",
        1,
        ("t.parquet", "Parquet"),
        setup=_truncate("grasp.parquet", 0.5, "t.parquet"),
    ),
    Case(  # a killed recording: its complete chunks are read, with a warning
        "mcap-truncated",
        "estimate {d}/t.mcap",
        0,
        ("t.mcap",),
        setup=_truncate_plain_mcap(0.5, "t.mcap"),
    ),
    Case(
        "mcap-garbage",
        "estimate {d}/g.mcap",
        1,
        ("g.mcap",),
        setup=_text("g.mcap", b"\x89MCAP0\r\n" + b"\x00" * 100),
    ),
    Case(
        "info-truncated-parquet",
        "info {d}/t.parquet",
        1,
        ("t.parquet",),
        setup=_truncate("grasp.parquet", 0.7, "t.parquet"),
    ),
    Case("rezero-needs-raw", "rezero {d}/grasp.csv", 1, ("needs a raw CSV",)),
    Case(
        "gauges-missing-column",
        "calibrate-gauges {d}/e.csv",
        1,
        ("lacks column(s) gauge2_raw",),
        setup=_text("e.csv", "position_m,mass_kg,gauge1_raw\n0.1,0.1,1\n"),
    ),
    # --- the debug switch and the good paths ----------------------------------------------
    Case(
        "debug-shows-traceback",
        "--debug estimate {d}/none.csv",
        1,
        ("Traceback", "no such recording"),
        traceback=True,
    ),
    Case(
        "uppercase-extension",
        "estimate {d}/G.CSV",
        0,
        ("1 contact",),
        setup=lambda d: shutil.copy(d / "grasp.csv", d / "G.CSV"),
        number=True,
    ),
    Case("parquet-ok", "estimate {d}/grasp.parquet", 0, ("1 contact",), number=True),
    Case("mcap-ok", "estimate {d}/grasp.mcap --batch", 0, ("1 contact",), number=True),
    Case("raw-ok", "estimate {d}/raw.csv", 0, ("1 contact",), number=True),
    # --- extras and API types
    Case(
        "convert-extra-named-like-core",
        "convert {d}/shadow.mcap {d}/out.csv",
        1,
        ("cannot write a CSV", "extra column 'gamma1'", "core column"),
        setup=_shadowing_mcap,
    ),
    Case(
        "mcap-extras-are-text",
        "estimate {d}/text.mcap --batch",
        1,
        ("sample_extras", "are not numbers"),
        setup=_text_extras_mcap,
    ),
    Case(
        "csv-old-mac-line-ends",
        "estimate {d}/mac.csv",
        0,
        ("1 contact",),
        setup=_old_mac,
        number=True,
    ),
    Case(
        "csv-seq-above-2-53",
        "estimate {d}/seq.csv",
        0,
        ("column 'seq'", "above 2^53", "read as"),
        setup=_big_seq,
        number=True,
    ),
    # --- live integrity and time
    # (the hostile byte streams themselves are in tests/test_live_integrity.py: they need a
    # port, not a file; here the emulated board's options)
    Case("emulate-protocol-4", "emulate --pty {d}/tty --protocol 4", 2, ("--protocol",)),
    Case("emulate-protocol-0", "emulate --pty {d}/tty --protocol 0", 2, ("--protocol",)),
    Case("emulate-seq-bits-7", "emulate --pty {d}/tty --seq-bits 7", 2, ("--seq-bits",)),
    Case("emulate-seq-bits-65", "emulate --pty {d}/tty --seq-bits 65", 2, ("--seq-bits",)),
    # --- config bounds and work size
    Case(
        "config-servo-compliance-above-bound",
        "estimate {d}/grasp.csv --config {d}/bad.toml",
        1,
        ("servo_compliance_rad_per_nm = 1000", "<= 2π / range_nm = 8.37758", "a full turn"),
        setup=_config("[estimator]\nservo_compliance_rad_per_nm = 1000\n"),
    ),
    Case(
        "config-key-the-paper-method-ignores",
        "estimate {d}/grasp.csv --config {d}/p.toml",
        0,
        ("warning:", "ignores offset_memory_s (with method = 'paper')", "1 contact"),
        setup=_config('[estimator]\nmethod = "paper"\noffset_memory_s = 5.0\n', "p.toml"),
    ),
    Case(
        "sidecar-nested-too-deeply",
        "estimate {d}/n.csv",
        1,
        ("n.csv.toml: unreadable metadata sidecar", "nested too deeply"),
        setup=_deep_sidecar,
        no_valid=True,
    ),
    Case(
        "sweep-billion-seeds",
        "sweep {d}/s.toml --out {d}/r.parquet",
        1,
        ("2e+09 tasks planned", "limit of 100000", "--force"),
        setup=_text(
            "s.toml",
            "[sweep]\ncontact_points_mm = [150, 210]\nseeds = 1000000000\n"
            '[[design]]\nname = "prototype"\n',
        ),
    ),
    # --- sample plausibility
    Case(
        "gauge-1-clipped-inside-range",
        "estimate {d}/bad.csv",
        0,
        ("with gauge 1 on a flat top", "an event during one keeps no estimate"),
        setup=_edit("gamma1", lambda a: np.clip(a, -0.02, 0.02)),
        no_valid=True,
    ),
    Case(
        "gauge-1-gain-doubled-free-motion",
        "estimate {d}/gain.csv",
        0,
        ("gauge 1 gain looks 2.0× the configured one",),
        setup=_doubled_gain_free_motion,
    ),
    Case(
        "gauge-1-jump-during-contact",  # 1.6 s, in the hold: 0.03 → 0.23 N·m for a sample
        "estimate {d}/bad.csv",
        0,
        ("1 sample(s) of a held contact dropped as wild (0 of them",),
        setup=_edit("gamma1", _one_sample(320, 0.2)),
        number=True,
    ),
    Case(
        "gauges-inconsistent-during-contact",  # gauge 2 above gauge 1 for a sample
        "estimate {d}/bad.csv",
        0,
        ("1 sample(s) of a held contact dropped as wild (1 of them",),
        setup=_edit("gamma2", _one_sample(320, 0.03)),
        number=True,
    ),
    Case(
        "gauge-1-jump-during-contact-paper-method",  # 0.03 → −0.17 N·m, the paper's estimator
        "estimate {d}/bad.csv --config {d}/paper.toml",
        0,
        ("1 sample(s) of a held contact dropped as wild (1 of them",),  # M1 < 0 < M2
        setup=_both(_edit("gamma1", _one_sample(320, -0.2)), _text("paper.toml", _PAPER)),
        number=True,
    ),
    Case(
        "gauge-1-jump-in-free-motion-paper-method",  # 0.15 s, at rest: above γ for a sample
        "estimate {d}/bad.csv --config {d}/paper.toml",
        0,
        ("1 contact event(s), estimator: paper",),
        setup=_both(_edit("gamma1", _one_sample(30, 0.2)), _text("paper.toml", _PAPER)),
        number=True,
    ),
    Case(
        "motor-angle-jump-during-contact",  # 1.6 s, in the hold: θm 0.3 rad off for a sample
        "estimate {d}/bad.csv",
        0,
        ("1 sample(s) with the motor angle farther from the last valid one than the servo",),
        setup=_edit("theta_m", _one_sample(320, 0.3)),
        number=True,
    ),
    Case(
        "gauge-1-gain-doubled-live",
        "live --port {d}/tty --exit-after-idle 1 --duration 60",
        0,
        ("warning: live: gauge 1 gain looks",),
        setup=_doubled_gain_live,
        writes=("tty",),
    ),
    # --- live integrity and time (the clean stream's impact: 1.745 s, one contact)
    Case(
        "live-crc16-collision-v2",
        "live --port {d}/tty --exit-after-idle 1 --duration 60",
        0,
        ("protocol v2", "impact at t = 1.745 s", "1 contact event(s)"),
        setup=_live_stream("crc16"),
        writes=("tty",),
        absent=("2 contact event(s)",),
    ),
    Case(
        "live-clock-steps-back",
        "live --port {d}/tty --exit-after-idle 1 --duration 60",
        0,
        ("clock stepped by -0.5000 s", "impact at t = 1.745 s", "1 contact event(s)"),
        setup=_live_stream("clock"),
        writes=("tty",),
    ),
    Case(
        "live-12-bit-seq-wraps",
        "live --port {d}/tty --exit-after-idle 1 --duration 60",
        0,
        ("impact at t = 1.745 s", "0 gap(s) / 0 missing", "1 contact event(s)"),
        setup=_live_stream("wrap"),
        writes=("tty",),
    ),
    # --- keys beyond their physical range
    Case(
        "config-release-force-above-bound",
        "estimate {d}/grasp.csv --config {d}/bad.toml",
        1,
        ("release_force_n = 1000", "<= range_nm / x2_m"),
        setup=_config("[estimator]\nrelease_force_n = 1000\n"),
    ),
    Case(
        "config-diameter-overflow",
        "estimate {d}/grasp.csv --config {d}/bad.toml",
        1,
        ("diameter_m = 1e+300", "<= length_m / 4"),
        setup=_config("[beam]\ndiameter_m = 1e300\n"),
    ),
    Case(
        "config-acceleration-filter-overflow",
        "estimate {d}/grasp.csv --config {d}/bad.toml",
        1,
        ("acceleration_filter_rad_s = 1e+300", "<= 100 / sample_period_s"),
        setup=_config("[estimator]\nacceleration_filter_rad_s = 1e300\n"),
    ),
]


# --- running ---------------------------------------------------------------------------------


@dataclass
class Outcome:
    case: Case
    code: int
    last: str
    traceback: bool
    changed: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def _snapshot(d: Path) -> dict[str, str]:
    out = {}
    for p in sorted(d.rglob("*")):
        rel = str(p.relative_to(d))
        if p.is_symlink():
            out[rel] = "link:" + os.readlink(p)
        elif p.is_fifo():
            out[rel] = "fifo"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "dir"
    return out


def _events(stdout: str) -> list[tuple[float, bool]]:
    """(x_c [mm], valid) of each row of the estimate table."""
    rows = []
    for line in stdout.splitlines():
        parts = line.split()
        if len(parts) >= 6 and parts[0].isdigit():
            rows.append((float(parts[3]) if parts[3] != "-" else math.nan, parts[5] == "yes"))
    return rows


def run_case(case: Case, base: Path, root: Path) -> Outcome:
    d = root / case.name
    shutil.copytree(base, d, symlinks=True)
    if case.setup is not None:
        case.setup(d)
    before = _snapshot(d)
    stdin = case.stdin(d) if callable(case.stdin) else case.stdin
    argv = shlex.split(case.args.format(d=d))
    result = CliRunner().invoke(cli, argv, input=stdin)
    text = result.output
    tb = "Traceback" in text or (
        result.exception is not None and not isinstance(result.exception, SystemExit)
    )
    lines = [line for line in text.splitlines() if line.strip()]
    last = lines[-1] if lines else ""
    # the key line: the error, or the warning / summary line of a successful run
    key = next((ln for ln in lines if ln.startswith(("Error:", "warning:"))), last)
    out = Outcome(case, result.exit_code, key.replace(str(d), "DIR"), tb)
    after = _snapshot(d)
    # a CSV the case writes comes with its sidecar NAME.csv.toml (the configuration)
    own = {*case.writes, *(f"{w}.toml" for w in case.writes if w.endswith(".csv"))}
    out.changed = sorted(
        k for k in set(before) | set(after) if before.get(k) != after.get(k) and k not in own
    )
    if result.exit_code != case.code:
        out.problems.append(f"exit {result.exit_code}, expected {case.code}")
    for w in case.words:
        if w.lower() not in text.lower():
            out.problems.append(f"missing {w!r}")
    for w in case.absent:
        if w in text:
            out.problems.append(f"unexpected {w!r}")
    if tb and not case.traceback:
        out.problems.append("traceback")
    if out.changed:
        out.problems.append(f"files changed: {out.changed}")
    if case.code == 0 and case.number:
        events = _events(result.stdout)
        if len(events) != 1 or not events[0][1] or abs(events[0][0] - 1e3 * X_C_M) > 1.0:
            out.problems.append(f"wrong numbers: {events} (expected one valid event at 200 mm)")
    for name, text_kept in case.keeps:
        if text_kept not in (d / name).read_text(encoding="utf-8"):
            out.problems.append(f"{name} lost {text_kept!r}")
    if case.no_valid and any(valid for _, valid in _events(result.stdout)):
        out.problems.append("wrong numbers: a valid estimate from flagged input")
    if case.code != 0 and _events(result.stdout):
        out.problems.append("printed estimates and failed")
    if out.problems:
        out.problems.append(f"output: {text[-600:]!r}")
    return out


#: A number printed at full precision (e.g. a threshold for the config file). Its last
#: digits follow the CPU (fused multiply-adds, NumPy's SIMD ``exp`` in the synthetic noise:
#: relative differences of ~1e-13 seen between machines), so the table keeps
#: :data:`_GOLDEN_DIGITS` significant digits, far above that round-off and far below what
#: would hide a wrong number.
_LONG_NUMBER = re.compile(r"\d+\.\d+(?:[eE][+-]?\d+)?")
_GOLDEN_DIGITS = 6


def _golden_digits(match: re.Match[str]) -> str:
    text = match.group()
    mantissa = text.split("e")[0].split("E")[0].replace(".", "").strip("0")
    if len(mantissa) <= _GOLDEN_DIGITS:
        return text
    return f"{float(text):.{_GOLDEN_DIGITS}g}"


def _table(outcomes: list[Outcome]) -> str:
    n = len(outcomes)
    tracebacks = sum(o.traceback and not o.case.traceback for o in outcomes)
    wrong = sum(any(p.startswith("wrong numbers") for p in o.problems) for o in outcomes)
    changed = sum(bool(o.changed) for o in outcomes)
    lines = [
        "# Torture suite: hostile input over every command",
        "",
        "Generated by `tests/test_torture.py` (`python -m tests.test_torture` rewrites it; the",
        "test fails when it is out of date). Each case runs in a directory of its own (`DIR`)",
        "holding a grasp at x_c = 200 mm (log CSV, raw CSV, Parquet, MCAP), a free motion, a",
        "calibration table and a config. A case passes when the exit status and the key words",
        "are as expected, nothing printed a traceback, no file changed except the case's own",
        "outputs, and a case that prints an estimate found the one contact at 200 mm ± 1 mm.",
        "",
        f"- cases: {n}",
        f"- tracebacks: {tracebacks} (besides the one `--debug` asks for)",
        f"- silent wrong numbers: {wrong}",
        f"- files changed: {changed}",
        f"- failing cases: {sum(bool(o.problems) for o in outcomes)}",
        "",
        "| # | case | command | exit | outcome (key line) |",
        "|---|---|---|---|---|",
    ]
    for i, o in enumerate(outcomes, 1):
        cmd = o.case.args.replace("{d}", "DIR")
        if o.case.stdin is not None:
            cmd += " < stdin"
        key = _LONG_NUMBER.sub(_golden_digits, o.last).replace("|", "\\|")
        if len(key) > 220:
            key = key[:217] + "..."
        lines.append(f"| {i} | {o.case.name} | `beaksense {cmd}` | {o.code} | {key} |")
    return "\n".join(lines) + "\n"


def run_all(root: Path) -> tuple[list[Outcome], str]:
    base = root / "_base"
    base.mkdir()
    _write_base(base)
    outcomes = [run_case(c, base, root) for c in CASES]
    for fd in _LOCKS:
        os.close(fd)
    _LOCKS.clear()
    return outcomes, _table(outcomes)


def test_case_names_are_unique_and_enough():
    names = [c.name for c in CASES]
    assert len(names) == len(set(names))
    assert len(CASES) >= 120


def test_torture(tmp_path):
    outcomes, table = run_all(tmp_path)
    failures = [f"{o.case.name}: {'; '.join(o.problems)}" for o in outcomes if o.problems]
    assert not failures, "\n".join(failures)
    assert DOC.read_text(encoding="utf-8") == table, "docs/torture.md is out of date"


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        found, text = run_all(Path(tmp))
    DOC.write_text(text, encoding="utf-8")
    bad = [o for o in found if o.problems]
    for o in bad:
        print(f"FAIL {o.case.name}: {'; '.join(o.problems)}", file=sys.stderr)
    print(f"{len(found)} cases, {len(bad)} failing; wrote {DOC}")
