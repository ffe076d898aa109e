"""The report's prose: every number comes from the metrics, the run plan or the paper.

Two checks: no number is typed in the prose of ``render.py`` and ``summary.py`` (their
string literals hold references such as "eq. 11" or "Fig. 5" and symbols such as x2, but
no quantity), and each section's text follows the metrics it is rendered from.
"""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pytest

from beaksense.report import render, summary
from beaksense.report.results import Metrics

REPO = Path(__file__).resolve().parents[1]
METRICS_JSON = REPO / "docs" / "results" / "metrics.json"

#: What a digit may belong to in the prose: references, symbols, identifiers, file names,
#: the K = 0 estimator's name and the factors of the printed formulas.
ALLOWED = [
    r"[Ee]qs?\. \d+(?:–\d+)?",  # eq. 11, Eqs. 10–12
    r"Figs?\. \d+(?:, \d+–\d+)?",  # Fig. 5, Figs. 2, 4–7
    r"\w*\d\w*\.png",  # figure files
    r"[A-Za-z_ΓΔωθρ]\d+",  # x2, Γ1, ω1, Δt1, x_k0_mm, INA125-class
    r"K ?= ?0",  # the K = 0 estimator
    r"/2",  # ρgL²/2, x2/2
    r"3 EI",  # the statics F = 3 EI Δθ / x_c²
]
FORMAT_SPEC = re.compile(r"[+]?\.?\d*[defg%]")


def _prose_literals(path: Path) -> list[tuple[int, str]]:
    """String literals of a module that are not docstrings or format specs."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.FunctionDef | ast.ClassDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                skip.add(id(first.value))
        if isinstance(node, ast.FormattedValue) and node.format_spec is not None:
            skip.update(id(n) for n in ast.walk(node.format_spec))
    return [
        (node.lineno, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and id(node) not in skip
        and not FORMAT_SPEC.fullmatch(node.value)
    ]


@pytest.mark.parametrize("module", [render, summary], ids=lambda m: m.__name__)
def test_no_number_is_typed_in_the_prose(module):
    typed = []
    for line, text in _prose_literals(Path(module.__file__)):
        rest = text
        for pattern in ALLOWED:
            rest = re.sub(pattern, "", rest)
        if re.search(r"[0-9]", rest):
            typed.append((line, text))
    assert not typed, typed


def test_metrics_round_trip_through_json(document, metrics):
    # the summary and the large-push series are records of their own, beside the metrics
    own = ("summary", "large_push")
    assert metrics.to_json() == {k: v for k, v in document.items() if k not in own}


def test_render_report_is_its_sections(document, metrics):
    text = render.render_report(document)
    for section in (
        render.render_table1,
        render.render_fig4,
        render.render_frequencies,
        render.render_sensor_model,
        render.render_fig5,
        render.render_fig6,
        render.render_table2,
        render.render_sensitivity,
    ):
        assert section(metrics) in text, section.__name__


def _with(metrics: Metrics, part: str, **changes) -> Metrics:
    return dataclasses.replace(
        metrics, **{part: dataclasses.replace(getattr(metrics, part), **changes)}
    )


def test_fig4_section_follows_its_metrics(metrics):
    before = render.render_fig4(metrics)
    assert f"moves by {metrics.fig4.x_spread_mm:.3f} mm" in before
    after = render.render_fig4(_with(metrics, "fig4", x_spread_mm=12.345))
    assert "moves by 12.345 mm" in after and after != before


def test_fig6_section_follows_the_zone_and_the_dwell(metrics):
    changed = _with(metrics, "meta", x_zone_mm=7.5, dwell_s=0.25)
    text = render.render_fig6(changed)
    assert "x_c ± 7.5 mm" in text
    assert "stays in it for 0.25 s" in text
    assert "close to the 7.5 mm zone edge" in text


def test_sensor_model_section_follows_the_noise(metrics):
    noise = metrics.noise
    changed = _with(
        metrics, "noise", gauge_noise_std_nm=3 * noise.gauge_adc_step_nm, encoder_quantisation=0.0
    )
    text = render.render_sensor_model(changed)
    assert "three ADC steps" in text
    assert "no encoder quantisation" in text
    assert "five ADC steps" in render.render_sensor_model(metrics)


def test_table2_section_follows_the_seeds_and_points(metrics):
    changed = _with(metrics, "experiments", seeds=7)
    assert render.render_table2(changed).startswith(
        f"## Table II and Fig. 7 — experiment-like grasps\n\n7 noise seeds × "
        f"{len(metrics.experiments.points_mm)} contact points"
    )


def test_quick_note_compares_with_the_full_plan(metrics):
    from beaksense.report.experiments import RunPlan

    quick = _with(metrics, "meta", quick=True)
    full = RunPlan.make(quick=False)
    text = render.render_header(quick)
    assert f"instead of {full.seeds}," in text
    assert f"instead of {full.n_free_motions}," in text
    assert "Quick run" not in render.render_header(metrics)


REPORT_MODULES = [
    "beaksense.report.analysis",
    "beaksense.report.experiments",
    "beaksense.report.figures",
    "beaksense.report.grasps",
    "beaksense.report.paper",
    "beaksense.report.plan",
    "beaksense.report.progress",
    "beaksense.report.records",
    "beaksense.report.render",
    "beaksense.report.results",
    "beaksense.report.run",
    "beaksense.report.summary",
    "beaksense.report.text",
    "beaksense.demo",
]


@pytest.mark.parametrize("module_name", REPORT_MODULES)
def test_report_functions_are_documented_and_typed(module_name):
    import importlib
    import inspect

    module = importlib.import_module(module_name)
    missing = []
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module_name:
            continue
        members = [(name, obj)] if inspect.isfunction(obj) else []
        if inspect.isclass(obj):
            members = [
                (f"{name}.{k}", v.__func__ if isinstance(v, classmethod) else v)
                for k, v in vars(obj).items()
                if not k.startswith("_") and (inspect.isfunction(v) or isinstance(v, classmethod))
            ]
        for label, fn in members:
            if not (fn.__doc__ or "").strip():
                missing.append(f"{label}: no docstring")
            if "return" not in fn.__annotations__:
                missing.append(f"{label}: no return annotation")
    assert not missing, missing


def test_worst_grasp_fields_skip_an_undetected_grasp():
    """An undetected grasp has no tip deflection (None): the worst-grasp summary takes the
    largest over the detected ones instead of failing to compare None with a number."""
    from beaksense.report.grasps import _worst_fields
    from beaksense.report.results import GraspRecord

    def grasp(detected: bool, deflection_pct: float | None) -> GraspRecord:
        estimate = {"x_err_mm": 1.0, "f_err_n": 0.1, "f_err_pct": 2.0} if detected else {}
        return GraspRecord(
            x_mm=200.0,
            f_true_n=1.0,
            n_events=int(detected),
            false_alarm=False,
            detected=detected,
            valid=detected,
            max_tip_deflection_pct_l=deflection_pct,
            **estimate,
        )

    fields = _worst_fields([grasp(True, 3.0), grasp(False, None), grasp(True, 4.5)], 300.0)
    assert fields["max_tip_deflection_pct_l"] == 4.5
    assert fields["worst_abs_x_err_mm"] == 1.0
