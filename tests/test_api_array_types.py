"""API errors are BeaksenseErrors: arrays that are not numbers (text, complex numbers,
dates) given to ``Recording.from_arrays``, to ``Recording(...)`` or through a recording to
``run_batch``/``run_streaming`` raise a ``LogFormatError`` naming the column, never a bare
NumPy ``ValueError``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseError, LogFormatError
from beaksense.estimation.pipeline import run_batch, run_streaming
from beaksense.recording import CORE_COLUMNS, Recording

Z = np.zeros(2)
T = np.array([0.0, 0.005])


@pytest.mark.parametrize(
    ("position", "name"), [(0, "t"), (1, "gamma1"), (2, "gamma2"), (3, "theta_m")]
)
def test_from_arrays_names_the_text_column(position: int, name: str) -> None:
    args = [T, Z, Z, Z]
    args[position] = np.array(["a", "b"])
    with pytest.raises(LogFormatError, match=rf"<memory>: column '{name}' holds text"):
        Recording.from_arrays(*args)


@pytest.mark.parametrize(
    ("values", "words"),
    [
        (np.array(["1.0", "2.0"]), "holds text"),
        (np.array([b"a", b"b"]), "holds bytes"),
        (np.array([1 + 2j, 3j]), "holds complex numbers"),
        (np.array(["2020-01-01", "2020-01-02"], dtype="M8[D]"), "holds dates"),
        (np.array([object(), object()], dtype=object), "holds values that are not numbers"),
        (["a", "b"], "holds text"),
    ],
)
def test_theta_l_and_extras_name_the_column(values: object, words: str) -> None:
    with pytest.raises(LogFormatError, match=f"column 'theta_l' {words}"):
        Recording.from_arrays(T, Z, Z, Z, values, source="src")
    with pytest.raises(LogFormatError, match=f"src: column 'note' {words}"):
        Recording.from_arrays(T, Z, Z, Z, extras={"note": values}, source="src")


def test_numbers_of_any_numeric_type_are_float64() -> None:
    rec = Recording.from_arrays(
        [0, 1], np.array([1, 2], dtype=np.int32), [True, False], np.float32([0.5, 0.25])
    )
    for column in rec.columns().values():
        assert column.dtype == np.float64
    np.testing.assert_array_equal(rec.gamma2, [1.0, 0.0])


def test_scalar_time_is_a_log_format_error() -> None:
    with pytest.raises(LogFormatError, match="column 't' has shape \\(\\), expected one"):
        Recording.from_arrays(0.0, Z, Z, Z)


@pytest.mark.parametrize("run", [run_batch, run_streaming])
def test_run_batch_and_streaming_get_a_beaksense_error(run) -> None:
    """A recording built directly (the dataclass) is checked as ``from_arrays`` is, so the
    pipelines never see text."""
    with pytest.raises(BeaksenseError, match="column 'gamma1' holds text"):
        run(SensorConfig(), Recording(T, np.array(["a", "b"]), Z, Z, Z))


def test_direct_construction_converts_numbers() -> None:
    rec = Recording([0.0, 0.005], [1, 2], Z, Z, Z, extras={"seq": [0, 1]})
    assert rec.gamma1.dtype == np.float64 and rec.extras["seq"].dtype == np.float64


def write_text_extras_mcap(path: Path, rec: Recording) -> None:
    """An MCAP of another writer whose ``/beaksense/sample_extras`` carry text
    (``string[] values``), one extra ``note`` per sample."""
    from mcap_ros2.writer import Writer

    from beaksense.io import mcap_io
    from beaksense.io.mcap_schema import HEADER_DEPS

    text_def = mcap_io.SAMPLE_EXTRAS_MSG.replace("float64[] values", "string[] values")
    with path.open("wb") as f:
        writer = Writer(f)
        sample = writer.register_msgdef("beaksense_msgs/msg/Sample", mcap_io.SAMPLE_DEF)
        extras = writer.register_msgdef("beaksense_msgs/msg/SampleExtras", text_def + HEADER_DEPS)
        writer._writer.add_metadata("beaksense", {"format_version": "2", "extras": '["note"]'})
        for i, t in enumerate(rec.t.tolist()):
            ns = round(t * 1e9)
            header = {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "b"}
            values = {c: float(getattr(rec, c)[i]) for c in CORE_COLUMNS}
            writer.write_message(
                mcap_io.TOPIC_SAMPLES, sample, {"header": header, **values}, ns, ns
            )
            writer.write_message(
                mcap_io.TOPIC_EXTRAS, extras, {"header": header, "values": ["abc"]}, ns, ns
            )
        writer.finish()


def test_mcap_extras_of_text_are_a_log_format_error(tmp_path: Path) -> None:
    pytest.importorskip("mcap_ros2")
    from beaksense.io.formats import iter_blocks, read_recording

    path = tmp_path / "text.mcap"
    write_text_extras_mcap(path, Recording.from_arrays(T, Z, Z, Z))
    message = r"text\.mcap: message 1 on /beaksense/sample_extras: its values \('abc'\) are not"
    with pytest.raises(LogFormatError, match=message):
        read_recording(path)
    with pytest.raises(LogFormatError, match=message):
        list(iter_blocks(path))
