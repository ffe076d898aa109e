"""The large-deflection estimator against the geometrically exact simulator (an independent
model: co-rotational finite elements in time, not the elastica table the estimator uses)."""

from __future__ import annotations

import math

from beaksense.report.large_push import (
    LargePushCase,
    render_large_push_section,
    run_large_push,
)


def test_exact_inverse_matches_the_nonlinear_simulator_where_linear_statics_refuse():
    cases = run_large_push(pushes_deg=(3.0, 20.0), points_m=(0.15, 0.29), servos=("rigid",))
    big = [c for c in cases if c.tip_deflection_pct > 20]
    assert big, "the series must reach large deflections"
    for c in cases:
        auto = c.scores["auto"]
        assert auto.valid, (c.contact_point_m, c.push_deg, auto.reason)
        # targets: contact point within 0.5 mm, force within 0.5 %
        assert abs(auto.contact_point_error_mm) <= 0.5, c
        assert abs(auto.force_error_pct) <= 0.5, c
    for c in big:  # beyond the 10 %-of-L rule the linear statics give no valid estimate
        assert not c.scores["linear"].valid and c.scores["linear"].reason


def test_the_report_section_is_rendered_from_the_cases():
    cases = run_large_push(pushes_deg=(3.0,), points_m=(0.15,), servos=("rigid",))
    doc = {"large_push": {"cases": [c.to_json() for c in cases]}}
    again = [LargePushCase.from_json(c) for c in doc["large_push"]["cases"]]
    assert again[0].scores["auto"].valid == cases[0].scores["auto"].valid
    assert math.isclose(again[0].true_force_n, cases[0].true_force_n)
    text = render_large_push_section(doc)
    assert "Large pushes" in text and "| rigid | 150 | 3 |" in text
    assert render_large_push_section({}) == ""
