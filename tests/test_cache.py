"""The disk cache of computed results (:mod:`beaksense.cache`): keys, safety, bit identity.

A cached result must be the fresh one bit for bit; a corrupt, truncated, foreign or
undecodable file is rebuilt, never trusted; concurrent writers never leave a torn file;
an unwritable cache only costs the rebuild. The design tables of a configuration read
back from the cache equal those a fresh process computes with SciPy, and reading them
does not import SciPy.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import beaksense
from beaksense import cache


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("BEAKSENSE_CACHE_DIR", str(tmp_path))
    return tmp_path


#: Arrays with the awkward values: −0.0, NaN with a payload, ±inf, subnormals, the
#: extremes of float64 and int64, an empty array, a 0-d array, a transposed view.
AWKWARD = {
    "floats": np.concatenate(
        (
            [-0.0, 0.0, np.inf, -np.inf, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308],
            np.array([0x7FF8DEADBEEF0001], dtype=np.uint64).view(np.float64),  # a NaN's payload
        )
    ),
    "ints": np.array([np.iinfo(np.int64).min, -1, 0, np.iinfo(np.int64).max]),
    "empty": np.empty(0, dtype=np.int64),
    "scalar": np.array(np.pi),
    "flags": np.array([True, False, True]),
    "matrix": np.arange(12.0).reshape(3, 4).T,  # not C-contiguous
}


class Counter:
    """A build that counts its calls."""

    def __init__(self, arrays):
        self.arrays, self.calls = arrays, 0

    def __call__(self):
        self.calls += 1
        return self.arrays


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_a_result_read_back_is_bit_identical_to_the_fresh_one(cache_dir):
    build = Counter(AWKWARD)
    fresh = cache.cached("awkward", 1, (1.5,), build, dict)
    stored = cache.cached("awkward", 1, (1.5,), build, dict)
    assert build.calls == 1  # the second came from the file
    assert set(fresh) == set(stored) == set(AWKWARD)
    for k, v in AWKWARD.items():
        assert same_bits(fresh[k], v), k
        assert same_bits(stored[k], v), k
    assert stored["floats"].flags.writeable  # like a fresh array


def test_the_key_holds_every_input_bit_the_version_and_the_package_version(monkeypatch):
    key = cache.cache_key
    base = key("t", 1, (0.1, np.arange(3.0)))
    assert key("t", 1, (0.1, np.arange(3.0))) == base
    assert key("t", 1, (np.nextafter(0.1, 1.0), np.arange(3.0))) != base  # one ulp
    assert key("t", 1, (0.0,)) != key("t", 1, (-0.0,))
    assert key("t", 1, (0.1, np.arange(3))) != base  # dtype
    assert key("t", 1, (0.1, np.arange(3.0).reshape(1, 3))) != base  # shape
    assert key("t", 1, (0.1, np.array([0.0, 1.0, 2.0 + 2**-51]))) != base  # bytes
    assert key("t", 2, (0.1, np.arange(3.0))) != base  # the table's format version
    assert key("u", 1, (0.1, np.arange(3.0))) != base  # the name
    assert key("t", 1, (1,)) != key("t", 1, (1.0,)) != key("t", 1, ("1",))
    monkeypatch.setattr(cache, "__version__", beaksense.__version__ + ".post1")
    assert key("t", 1, (0.1, np.arange(3.0))) != base  # the package version
    with pytest.raises(TypeError, match="cannot key"):
        key("t", 1, (object(),))


def test_the_key_follows_the_source_that_computes_the_result(tmp_path, monkeypatch):
    """An edit of a module that computes a cached result is a new key: an edited formula
    never reads a table its old code made."""
    (tmp_path / "model").mkdir()
    src = tmp_path / "model" / "table.py"
    src.write_text("def build(): return 1\n")
    monkeypatch.setattr(cache, "_PACKAGE", tmp_path)
    monkeypatch.setattr(cache, "_SOURCE_DIGEST", [])
    before = cache.cache_key("t", 1, (0.5,))
    monkeypatch.setattr(cache, "_SOURCE_DIGEST", [])
    assert cache.cache_key("t", 1, (0.5,)) == before
    src.write_text("def build(): return 2\n")
    monkeypatch.setattr(cache, "_SOURCE_DIGEST", [])
    assert cache.cache_key("t", 1, (0.5,)) != before


def test_the_source_files_are_those_that_build_cached_results():
    """Every module that calls ``cached(`` is among the hashed sources."""
    package = Path(cache.__file__).parent
    hashed = {p for pattern in cache.SOURCE_FILES for p in package.glob(pattern)}
    callers = {p for p in package.rglob("*.py") if "cached(" in p.read_text(encoding="utf-8")}
    assert callers - {package / "cache.py"} <= hashed, callers - hashed


def _garble(path):
    data = bytearray(path.read_bytes())
    data[-5] ^= 0x01  # one bit of the last array
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda p: p.write_bytes(b""), id="empty"),
        pytest.param(lambda p: p.write_bytes(p.read_bytes()[:-9]), id="truncated"),
        pytest.param(lambda p: p.write_bytes(b"PK\x03\x04 not ours\n\x00\x01"), id="garbage"),
        pytest.param(lambda p: p.write_bytes(p.read_bytes().split(b"\n", 1)[1]), id="no-header"),
        pytest.param(_garble, id="one-bit-flipped"),
    ],
)
def test_a_corrupt_file_is_ignored_and_rebuilt(cache_dir, damage):
    arrays = {"x": np.linspace(0.0, 1.0, 50)}
    build = Counter(arrays)
    cache.cached("t", 1, (2.0,), build, dict)
    path = cache.cache_path("t", 1, (2.0,))
    damage(path)
    assert cache.read_arrays(path, cache.cache_key("t", 1, (2.0,))) is None
    out = cache.cached("t", 1, (2.0,), build, dict)
    assert build.calls == 2 and same_bits(out["x"], arrays["x"])
    # ... and the rebuilt file is whole again
    assert cache.cached("t", 1, (2.0,), build, dict) and build.calls == 2


def test_a_foreign_file_is_ignored_and_rebuilt(cache_dir):
    """A whole, valid file of another key (copied, or a hash prefix collision) under this
    key's name is not trusted."""
    cache.cached("t", 1, (3.0,), Counter({"x": np.zeros(4)}), dict)
    foreign = cache.cache_path("t", 1, (3.0,)).read_bytes()
    path = cache.cache_path("t", 1, (4.0,))
    path.write_bytes(foreign)
    build = Counter({"x": np.ones(4)})
    assert same_bits(cache.cached("t", 1, (4.0,), build, dict)["x"], np.ones(4))
    assert build.calls == 1


def test_a_file_the_decoder_refuses_is_rebuilt(cache_dir):
    """A file of the right key whose arrays do not decode (another layout) is rebuilt."""
    key = cache.cache_key("t", 1, ())
    assert cache.write_arrays(cache.cache_path("t", 1, ()), key, {"x": np.zeros(3)})
    build = Counter({"x": np.zeros((2, 2))})
    out = cache.cached("t", 1, (), build, lambda z: cache.float_array(z["x"], (2, 2)))
    assert build.calls == 1 and out.shape == (2, 2)


def test_a_header_with_a_bad_dtype_or_shape_is_refused(cache_dir):
    path = cache.cache_path("t", 1, ())
    key = cache.cache_key("t", 1, ())
    payload = np.zeros(2).tobytes()
    for arrays in ([["x", "|O", [2]]], [["x", "<f8", [-1]]], [["x", "<f8", [3]]]):
        header = {"key": key, "arrays": arrays, "sha256": hashlib.sha256(payload).hexdigest()}
        path.write_bytes(json.dumps(header).encode() + b"\n" + payload)
        assert cache.read_arrays(path, key) is None, arrays


def test_an_unwritable_cache_only_costs_the_rebuild(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("BEAKSENSE_CACHE_DIR", str(blocker / "cache"))
    build = Counter({"x": np.arange(3.0)})
    assert same_bits(cache.cached("t", 1, (), build, dict)["x"], np.arange(3.0))
    assert same_bits(cache.cached("t", 1, (), build, dict)["x"], np.arange(3.0))
    assert build.calls == 2
    with pytest.raises(TypeError, match="float arrays only"):
        cache.write_arrays(tmp_path / "x", "k", {"s": np.array(["text"])})


WRITER = """
import sys
import numpy as np
from beaksense import cache
path, key, n = cache.cache_path("race", 1, ()), cache.cache_key("race", 1, ()), int(sys.argv[1])
arrays = {"x": np.arange(n, dtype=float), "y": -np.arange(n, dtype=float)}
for _ in range(40):
    assert cache.write_arrays(path, key, arrays)
"""


def test_concurrent_writers_never_leave_a_torn_file(cache_dir):
    """Four processes rewrite one 2 MB result 40 times each while this one reads it: every
    read after the first is whole (a torn file would fail its hash and read as None),
    and no temporary file is left behind."""
    n = 1 << 17
    env = {"BEAKSENSE_CACHE_DIR": str(cache_dir), "PYTHONPATH": ":".join(sys.path)}
    writers = [subprocess.Popen([sys.executable, "-c", WRITER, str(n)], env=env) for _ in range(4)]
    path, key = cache.cache_path("race", 1, ()), cache.cache_key("race", 1, ())
    seen = misses_after_first = 0
    while any(w.poll() is None for w in writers):
        got = cache.read_arrays(path, key)
        if got is None:
            misses_after_first += seen > 0
            continue
        seen += 1
        assert same_bits(got["x"], np.arange(n, dtype=float))
        assert same_bits(got["y"], -np.arange(n, dtype=float))
    assert all(w.wait() == 0 for w in writers)
    assert misses_after_first == 0
    assert cache.read_arrays(path, key) is not None
    assert [p.name for p in cache_dir.iterdir()] == [path.name]


DESIGN = """
import json, sys
import numpy as np
from beaksense.config import SensorConfig
from beaksense.estimation.observer import observer_design
from beaksense.estimation.pipeline import frequency_estimator
from beaksense.model import modes
from beaksense.model.free_motion import free_motion_model, transfer_functions

cfg = SensorConfig()
d = observer_design(cfg)
m = free_motion_model(cfg, cfg.gauges.x2_m)
tables = {
    "observer": [d.phi, d.gamma, d.c, d.d, d.k, d.innovation_covariance, d.static_gain],
    "first_mode_range": modes.first_mode_range(cfg, 0.3, 1.0),
    "modal_force_weights": modes.modal_force_weights(cfg),
    "contact_frequencies": modes.contact_frequency_table(cfg, [0.4, 0.7, 1.0], 2).tolist(),
    "mode": [m.p1, m.r1, m.g1],
    "transfer": [[c.tolist() for c in tf] for tf in transfer_functions(m, 0.005)],
    "witness": frequency_estimator(cfg).rising.omegas,
}
scipy = sorted(k for k in sys.modules if k == "scipy" or k.startswith("scipy."))
print(json.dumps({"repr": repr(tables), "scipy": scipy[:3]}))  # float repr is exact
"""


def _design_tables(cache_dir) -> dict:
    env = {"BEAKSENSE_CACHE_DIR": str(cache_dir), "PYTHONPATH": ":".join(sys.path)}
    r = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(DESIGN)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_the_design_tables_read_back_equal_scipys_bit_for_bit(cache_dir):
    """A cold process computes the tables with SciPy and caches them; a warm one reads
    them without importing SciPy, and gets the same floats (repr is exact for floats)."""
    cold = _design_tables(cache_dir)
    assert cold["scipy"], "the cold process should have computed with SciPy"
    files = sorted(p.name.rsplit("-", 1)[0] for p in cache_dir.iterdir())
    for name in ("riccati", "foh-discretisation", "contact-roots", "free-mode-integrals"):
        assert name in files, files
    warm = _design_tables(cache_dir)
    assert warm["scipy"] == []
    assert warm["repr"] == cold["repr"]
