"""The batch driver: blocks of samples through the kernels' array twins
(:class:`BatchPipeline`), carrying the state from block to block, so a file read in blocks
equals streaming sample for sample in constant memory; and the choice of its per-sample
loops (NumPy, or compiled with numba: :func:`uses_compiled_kernels`, docs/batch.md).

The paper method's free, settling and released samples go in runs through the array
kernels; an impact's candidate and a contact's samples through the paper method's
per-sample code (:class:`~beaksense.estimation.pipeline_paper.PaperMethod`). The beaksense
method's blocks are stepped sample by sample through a streaming pipeline.
"""

from __future__ import annotations

import functools
import importlib.util
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import MissingExtraError, UsageError
from beaksense.estimation.contact import Reason
from beaksense.estimation.events import ContactEvent, Phase
from beaksense.estimation.pipeline_base import (
    _AFTER_FINISH,
    _ESTIMATING,
    _FREE,
    _NAN,
    _NO_DATA,
    _RELEASED,
    _SETTLING,
)
from beaksense.estimation.pipeline_paper import PaperMethod
from beaksense.estimation.results import PipelineResult
from beaksense.estimation.streaming import StreamingPipeline, step_samples
from beaksense.model.free_motion import FreeMotionBlock

#: Samples the batch pipeline works on at a time (any value gives the same results).
WORK_SAMPLES = 1 << 16

#: Samples of the first run through the array kernels after a contact (the paper method's
#: batch driver; each run without one is four times longer; any value gives the same
#: results).
RUN_SAMPLES = 4096

#: Per-sample loops of the batch pipeline (``BatchPipeline(kernel=...)``).
BATCH_KERNELS = ("auto", "compiled", "numpy")

#: Samples of one block from which ``kernel="auto"`` loads the compiled loops when numba
#: is installed but not yet imported: below it, numba's one-off start-up in a fresh process
#: (importing it, loading the cached machine code: ≈ 0.3 s) costs more than the compiled
#: loops save over the NumPy ones (≈ 60–80 ns/sample); measured 4.1e6–4.7e6 samples on the
#: development machine (``benchmarks/bench_files.py --batch`` reports both costs).
COMPILED_BREAK_EVEN_SAMPLES = 5_000_000

_COMPILED_MODULE = "beaksense.estimation.compiled_batch"


@functools.lru_cache(maxsize=1)
def _numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def compiled_batch_kernels() -> Any:
    """The module of compiled loops (:mod:`beaksense.estimation.compiled_batch`), or the
    reason it cannot be had (a str). Imports numba the first time."""
    if not _numba_installed():
        return "numba is not installed (pip install 'beaksense[fast]')"
    try:
        # start-up: the compiled batch loads numba
        from beaksense.estimation import compiled_batch
    except ImportError as exc:  # numba present but unusable (e.g. an unsupported NumPy)
        return f"numba cannot be imported: {exc}"
    return compiled_batch


def uses_compiled_kernels(block_samples: int, kernel: str = "auto") -> bool:
    """Whether a block of ``block_samples`` goes through the compiled loops.

    ``"numpy"``: never; ``"compiled"``: always; ``"auto"``: when numba is installed and
    either already loaded by this module (its start-up is paid) or the block has at least
    :data:`COMPILED_BREAK_EVEN_SAMPLES` samples (it repays it). Does not import numba.
    """
    if kernel == "numpy":
        return False
    if kernel == "compiled" or _COMPILED_MODULE in sys.modules:
        return True
    return block_samples >= COMPILED_BREAK_EVEN_SAMPLES and _numba_installed()


def beyond_threshold_arrays(
    residue_nm: NDArray[np.float64], threshold_nm: float
) -> NDArray[np.bool_]:
    """Array twin of :func:`~beaksense.estimation.detection.beyond_threshold` (|r| > γ,
    False for NaN), element-wise; overwrites ``residue_nm`` with |r| (the search's
    scratch)."""
    np.abs(residue_nm, out=residue_nm)
    return residue_nm > threshold_nm


def _batch_outputs(t: NDArray[np.float64], threshold_nm: float) -> PipelineResult:
    """The paper method's outputs for a block: the float columns uninitialised (each piece
    fills them), no uncertainty, a constant threshold (read-only views)."""
    n = t.size
    none = np.broadcast_to(np.float64(np.nan), (n,))
    return PipelineResult(
        t=t,
        phase=np.zeros(n, dtype=np.int8),
        residue_nm=np.empty(n),
        gamma1_filtered_nm=np.empty(n),
        gamma2_filtered_nm=np.empty(n),
        theta_u_filtered_rad=np.empty(n),
        contact_point_m=np.empty(n),
        force_n=np.empty(n),
        reason=np.full(n, Reason.NOT_ESTIMATING, dtype=np.int8),
        threshold_nm=threshold_nm,
        contact_point_std_m=none,
        force_std_n=none,
        detection_threshold_nm=np.broadcast_to(np.float64(threshold_nm), (n,)),
    )


class BatchPipeline(PaperMethod):
    """The pipeline over blocks of samples, through the kernels' array twins.

    Each :meth:`process` call takes the next block of a recording and returns its
    per-sample outputs; the state (filters, free-motion model, phase, open event) carries
    over to the next block, so any split of a recording into blocks gives the outputs of
    :class:`StreamingPipeline` on it. Memory is O(block size).

    Parameters are those of :class:`StreamingPipeline`, and

    kernel : {"auto", "compiled", "numpy"}
        The paper method's per-sample recurrences (the low-pass filters and the phase
        walk: free-motion residue, impact, settle, release, re-arm): vectorised NumPy
        (``lfilter``, a residue search per free segment), or loops compiled with numba
        (:mod:`beaksense.estimation.compiled_batch`, the ``fast`` extra). ``"auto"``
        chooses per block (:func:`uses_compiled_kernels`). Both give the same results.

    Raises
    ------
    beaksense.errors.UsageError
        An unknown ``kernel``.
    beaksense.errors.MissingExtraError
        ``kernel="compiled"`` without a usable numba.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        gravity_compensation: bool = True,
        threshold_nm: float | None = None,
        kernel: str = "auto",
    ) -> None:
        if kernel not in BATCH_KERNELS:
            raise UsageError(f"kernel = {kernel!r} must be one of {', '.join(BATCH_KERNELS)}")
        self.kernel = kernel
        super().__init__(cfg, gravity_compensation, threshold_nm)
        self._compiled: Any = None  # the compiled loops' module, for the current block
        self._coef: NDArray[np.float64] | None = None  # their constants (built once)
        if kernel == "compiled":  # fail now, not at the first block, without numba
            reason = compiled_batch_kernels()
            if isinstance(reason, str):
                raise MissingExtraError(f"kernel = 'compiled' is unavailable: {reason}")

    def reset(self) -> None:
        """Forget all state, as a new pipeline."""
        self._reset_state()
        self.index = 0  # index of the next sample
        self._chunk = 512
        self._run = RUN_SAMPLES  # samples of the next run through the array kernels
        if self.method == "beaksense":
            self._stepper = StreamingPipeline(self._cfg, True, self.threshold_nm)
            self.events = self._stepper.events

    def finish(self) -> list[ContactEvent]:
        """Close the open event (end of recording) and return all events."""
        if self.method == "beaksense":
            self._finished = True
            self.current_event = None
            return self._stepper.finish()
        return super().finish()

    def _process_stepwise(
        self, t: NDArray[np.float64], cols: list[NDArray[np.float64]]
    ) -> PipelineResult:
        """The beaksense method's block: its scalar kernels, sample by sample (the same
        code as :class:`StreamingPipeline`, so the same results)."""
        p = self._stepper
        closed_before = len(self.events)
        out = step_samples(p, t, cols)
        self.index += t.size
        self.phase, self.current_event = p.phase, p.current_event
        out.events = self.events[closed_before:]
        return out

    def process(
        self,
        t_s: NDArray[np.float64],
        gamma1_nm: NDArray[np.float64],
        gamma2_nm: NDArray[np.float64],
        theta_m_rad: NDArray[np.float64],
        theta_l_rad: NDArray[np.float64] | None = None,
    ) -> PipelineResult:
        """Run the next block of samples; return its outputs and the events it closed.

        Long blocks are worked through in pieces of ``WORK_SAMPLES`` (same results): the
        temporaries stay small and in cache.
        """
        if self._finished:
            raise UsageError(_AFTER_FINISH)
        t = np.asarray(t_s, dtype=float)
        cols = [np.asarray(c, dtype=float) for c in (gamma1_nm, gamma2_nm, theta_m_rad)]
        cols.append(np.zeros(t.size) if theta_l_rad is None else np.asarray(theta_l_rad, float))
        if self.method == "beaksense":
            return self._process_stepwise(t, cols)
        self._compiled = None
        if uses_compiled_kernels(t.size, self.kernel):
            module = compiled_batch_kernels()
            self._compiled = None if isinstance(module, str) else module
        out = _batch_outputs(t, self.threshold_nm)
        closed_before = len(self.events)
        for a in range(0, t.size, WORK_SAMPLES):
            b = min(t.size, a + WORK_SAMPLES)
            self._process_piece(out, a, b, t[a:b], *(c[a:b] for c in cols))
        out.events = self.events[closed_before:]
        return out

    def _process_piece(
        self,
        out: PipelineResult,
        a: int,
        b: int,
        t: NDArray[np.float64],
        g1: NDArray[np.float64],
        g2: NDArray[np.float64],
        tm: NDArray[np.float64],
        tl: NDArray[np.float64],
    ) -> None:
        """Samples [a, b) of ``out``'s block."""
        k0, n = self.index, b - a
        self.index += n
        cb = self.conditioner.condition_arrays(k0, t, g1, g2, tm, tl)
        std_x, std_f, thr = out.contact_point_std_m, out.force_std_n, out.detection_threshold_nm
        assert std_x is not None and std_f is not None and thr is not None  # __post_init__
        piece = PipelineResult(
            t=out.t[a:b],
            phase=out.phase[a:b],
            residue_nm=out.residue_nm[a:b],
            gamma1_filtered_nm=out.gamma1_filtered_nm[a:b],
            gamma2_filtered_nm=out.gamma2_filtered_nm[a:b],
            theta_u_filtered_rad=out.theta_u_filtered_rad[a:b],
            contact_point_m=out.contact_point_m[a:b],
            force_n=out.force_n[a:b],
            reason=out.reason[a:b],
            contact_point_std_m=std_x[a:b],
            force_std_n=std_f[a:b],
            detection_threshold_nm=thr[a:b],
        )
        # the columns were allocated uninitialised: NaN where nothing is written (here, in
        # the piece, so that the memory is touched once and while it is in cache; the
        # compiled walk and the contact's steps write the residue of the samples they take)
        first = cb.first
        piece.residue_nm[: first if self._compiled is not None else n] = _NAN
        piece.contact_point_m[:] = _NAN
        piece.force_n[:] = _NAN
        for column in (
            piece.gamma1_filtered_nm,
            piece.gamma2_filtered_nm,
            piece.theta_u_filtered_rad,
        ):
            column[:first] = _NAN
        if first < n:
            self._process_valid(piece, cb, k0 + first, slice(first, n))
        bad = ~cb.ok
        if bad.any():
            piece.reason[bad & (piece.phase != _ESTIMATING)] = Reason.NON_FINITE_INPUT

    def _process_valid(self, out: PipelineResult, cb: Any, kb: int, s: slice) -> None:
        """Everything from the first usable sample ``s.start`` (stream index ``kb``) on:
        the free, settling and released samples in runs through the array kernels (NumPy
        or compiled), each run up to the next contact's first estimating sample; a
        contact's samples one at a time (:meth:`_step_contact`, the streaming path's
        own logic, with the plausibility rules of a held contact)."""
        if self.phase == _NO_DATA:
            i = s.start
            tl0 = float(cb.theta_l[i])
            theta_u0 = float(cb.theta_m[i]) + tl0
            self.filters.start(float(cb.gamma1[i]), float(cb.gamma2[i]), theta_u0, tl0)
            self.predictor.reset(theta_u0)
            self.phase = _FREE
        pos, stop, run = s.start, s.stop, self._run
        step = False  # the next sample is the per-sample code's
        while pos < stop:
            k = kb + pos - s.start
            if (
                step
                or self.phase == _ESTIMATING
                or self._held_impact is not None
                or (self.phase == _SETTLING and k >= self._phase_until)
            ):
                pos = self._step_samples(out, cb, k, pos, stop)
                run, step = RUN_SAMPLES, False
            else:
                end = min(stop, pos + run)
                reached = self._process_run(out, cb, k, slice(pos, end))
                step = reached < end
                run = run if step else run * 4
                pos = reached
        self._run = run

    def _step_samples(self, out: PipelineResult, cb: Any, k: int, pos: int, stop: int) -> int:
        """Samples from ``pos`` (stream index ``k``) one at a time with the streaming
        path's code (:meth:`PaperMethod._paper_step`): an impact's candidate and the
        sample that decides it, a contact up to its release; up to ``stop``. The index
        after the last one."""
        ok, t = cb.ok, cb.t
        g1, g2, tm, tl = cb.gamma1, cb.gamma2, cb.theta_m, cb.theta_l
        phase, residue, reason = out.phase, out.residue_nm, out.reason
        f1, f2, fth = out.gamma1_filtered_nm, out.gamma2_filtered_nm, out.theta_u_filtered_rad
        xc, fc = out.contact_point_m, out.force_n
        step = self._paper_step
        for i in range(pos, stop):
            ph = step(
                k, bool(ok[i]), float(t[i]), float(g1[i]), float(g2[i]), float(tm[i]), float(tl[i])
            )
            phase[i] = ph
            reason[i] = self.reason
            residue[i] = self.residue_nm
            f1[i], f2[i], fth[i] = (
                self.gamma1_filtered_nm,
                self.gamma2_filtered_nm,
                self.theta_u_filtered_rad,
            )
            xc[i], fc[i] = self.contact_point_m, self.force_n
            k += 1
            if self._held_impact is None and (
                ph is _FREE or ph is _RELEASED or (ph is _SETTLING and k < self._phase_until)
            ):
                return i + 1
        return stop

    def _process_run(self, out: PipelineResult, cb: Any, kb: int, s: slice) -> int:
        """Free, settling and released samples from ``s.start`` (stream index ``kb``)
        through the array kernels, up to the first that needs the per-sample code (a free
        sample beyond the impact threshold, a contact's first estimating sample: its
        index) or ``s.stop``; the filters are left at the state after the last sample
        taken."""
        g1, g2, tm, tl = cb.gamma1[s], cb.gamma2[s], cb.theta_m[s], cb.theta_l[s]
        ok, t = cb.ok[s], cb.t[s]
        f1, f2, fth = (
            out.gamma1_filtered_nm[s],
            out.gamma2_filtered_nm[s],
            out.theta_u_filtered_rad[s],
        )
        f = self.filters
        before = (f.y1, f.y2, f.yth, f.yl)
        released_before = self.phase == _RELEASED
        compiled = self._compiled
        if compiled is not None:
            theta_model = np.empty(f1.size)
            self._filter_compiled(compiled, g1, g2, tm, tl, f1, f2, fth, theta_model)
            taken = self._walk_compiled(compiled, out, s, theta_model, g1, ok, t, kb)
        else:
            y1, y2, yth, ytl = f.filter_arrays(g1, g2, tm + tl, tl)
            f1[:], f2[:], fth[:] = y1, y2, yth
            theta_model = tm + ytl  # θm + low-passed θl (IMU) for the free-motion model
            free = self.predictor.block(theta_model, g1)
            taken = self._walk_phases(out.phase[s], out.residue_nm[s], free, ok, t, kb)
        if taken:  # the last valid sample taken: what a held one's gauges read instead
            seen = ok[:taken]
            j = taken - 1 - int(seen[::-1].argmax())
            if seen[j]:
                self._last_raw = (float(g1[j]), float(g2[j]), float(tm[j]), float(tl[j]))
            self._note_free(out.phase[s][:taken], seen, g1, g2, released_before)
        if taken < f1.size:  # stopped: the filters' state after the last sample taken
            f.y1, f.y2, f.yth, f.yl = before
            if taken:
                part = slice(0, taken)
                if compiled is not None:
                    scratch = [np.empty(taken) for _ in range(4)]
                    self._filter_compiled(
                        compiled, g1[part], g2[part], tm[part], tl[part], *scratch
                    )
                else:
                    f.filter_arrays(g1[part], g2[part], tm[part] + tl[part], tl[part])
        return s.start + taken

    def _note_free(
        self,
        phase: NDArray[Any],
        ok: NDArray[np.bool_],
        g1: NDArray[np.float64],
        g2: NDArray[np.float64],
        released_before: bool,
    ) -> None:
        """The valid free samples of a run into the window of the paper method's noise
        floor, as :meth:`PaperMethod._paper_step` takes them one at a time: the window
        starts afresh at the first free sample after a release (``released_before``: the
        sample before the run was a released one)."""
        released = np.flatnonzero(phase == _RELEASED)
        start = 0
        if released.size or released_before:
            self._free_gauges.clear()
            start = int(released[-1]) + 1 if released.size else 0
        keep = np.flatnonzero((phase[start:] == _FREE) & ok[start : phase.size]) + start
        keep = keep[-self._free_gauges.maxlen :]  # type: ignore[operator]
        self._free_gauges.extend(zip(g1[keep].tolist(), g2[keep].tolist(), strict=True))

    def _filter_compiled(
        self,
        compiled: Any,
        g1: NDArray[np.float64],
        g2: NDArray[np.float64],
        tm: NDArray[np.float64],
        tl: NDArray[np.float64],
        f1: NDArray[np.float64],
        f2: NDArray[np.float64],
        fth: NDArray[np.float64],
        theta_model: NDArray[np.float64],
    ) -> None:
        """:meth:`SignalFilters.filter_arrays` by the compiled loop, into the outputs."""
        f = self.filters
        state = np.array([f.y1, f.y2, f.yth, f.yl])
        coef = np.array([f.b0, f.a, f.bl, f.al])
        c = np.ascontiguousarray
        compiled.filter_block(c(g1), c(g2), c(tm), c(tl), f1, f2, fth, theta_model, state, coef)
        f.y1, f.y2, f.yth, f.yl = state.tolist()

    def _walk_compiled(
        self,
        compiled: Any,
        out: PipelineResult,
        s: slice,
        theta_model: NDArray[np.float64],
        g1: NDArray[np.float64],
        ok: NDArray[np.bool_],
        t: NDArray[np.float64],
        kb: int,
    ) -> int:
        """:meth:`_walk_phases` by the compiled loop (the same phases and residues); the
        samples it walked."""
        p = self.predictor
        phase = out.phase[s]
        istate = np.array([int(self.phase), self._phase_until - kb, phase.size], dtype=np.int64)
        fstate = np.array([p.theta0_rad, p.ug0, p.static_nm, p.z0, p.z1, p.z2, p.z3])
        compiled.walk_block(
            phase,
            out.residue_nm[s],
            theta_model,
            np.cos(theta_model),
            np.ascontiguousarray(g1),
            np.ascontiguousarray(ok),
            istate,
            fstate,
            self._walk_coefficients(compiled),
        )
        (p.theta0_rad, p.ug0, p.static_nm, p.z0, p.z1, p.z2, p.z3) = fstate.tolist()
        self.phase = Phase(int(istate[0]))
        self._phase_until = kb + int(istate[1])
        return int(istate[2])

    def _walk_coefficients(self, compiled: Any) -> NDArray[np.float64]:
        """The compiled walk's ``coef``: the free-motion filters and the constants of the
        impact test (``compiled.WALK_CONSTANTS``)."""
        coef = self._coef
        if coef is None:
            p = self.predictor
            values = {
                "threshold_nm": self.threshold_nm,
                "gravity_m_s2": p.gravity_m_s2,
                "gravity_arm_kg": p.gravity_arm_kg,
            }
            coef = self._coef = np.array(
                [
                    *p.b_theta,
                    *p.b_gravity,
                    *p.a_den[1:],
                    *(values[name] for name in compiled.WALK_CONSTANTS),
                ],
                dtype=np.float64,
            )
        return coef

    def _walk_phases(
        self,
        phase: NDArray[np.int8],
        residue: NDArray[np.float64],
        free: FreeMotionBlock,
        ok: NDArray[np.bool_],
        t: NDArray[np.float64],
        kb: int,
    ) -> int:
        """Fill the phases of a run of free, settling and released samples, up to the
        first free one beyond the impact threshold or a contact's first estimating sample;
        return how many it filled (the free-motion model's state is that before the
        next)."""
        m = phase.size
        ph, pos = self.phase, 0
        while pos < m:
            if ph in (_RELEASED, _SETTLING):
                end = max(pos, self._phase_until - kb)
                if end >= m:
                    phase[pos:] = ph
                    pos = m
                    break
                phase[pos:end] = ph
                pos = end
                if ph == _SETTLING:  # the contact's first estimating sample: stepped
                    break
                ph = _FREE
                self.predictor.reset(float(free.theta[pos]))
            else:  # FREE until the first valid sample with |Γ1 − Γ1^p| > γ: the per-sample
                # code's (a held jump or an impact, decided by the sample after it)
                j = self._find_impact(pos, free, ok, residue)
                phase[pos:j] = _FREE
                self.predictor.predict_arrays(free.theta[pos:j])  # the model's state on
                pos = j
                break
        self.phase = ph
        return pos

    def _find_impact(
        self,
        start: int,
        free: FreeMotionBlock,
        ok: NDArray[np.bool_],
        residue: NDArray[np.float64],
    ) -> int:
        """Residues of the free segment from ``start``, chunk by chunk; the impact index
        (first valid sample with |Γ1 − Γ1^p| > γ, paper IV-A), or ``len`` if none."""
        m = residue.size
        gamma = self.threshold_nm
        segment = free.segment(start)
        pos, chunk = start, self._chunk
        while pos < m:
            end = min(m, pos + chunk)
            r = free.residue(segment, pos, end)  # Γ1 − Γ1^p (the free-motion model's)
            residue[pos:end] = r
            over = beyond_threshold_arrays(r, gamma)
            h = int(over.argmax())
            if over[h]:
                if not ok[pos + h]:  # the first crossing is a held sample: look further
                    hits = np.flatnonzero(over & ok[pos:end])
                    h = int(hits[0]) if hits.size else -1
                if h >= 0:
                    residue[pos + h + 1 : end] = np.nan
                    self._chunk = max(64, pos + h + 1 - start)
                    return pos + h
            pos, chunk = end, chunk * 4
        return m
