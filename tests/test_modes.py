"""Contact-mode and free-cantilever frequencies against an independent FE eigenproblem."""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.errors import ModelError
from beaksense.model import modes
from tests.reference_fe import Cantilever


@pytest.fixture(scope="module")
def fe(cfg):
    return Cantilever(cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m, 120)


@pytest.mark.parametrize("ratio", [0.3, 0.5, 0.78, 0.9, 1.0])
def test_first_three_contact_modes_match_fe_eigenvalues(cfg, fe, ratio):
    reference = fe.frequencies(pin_at=ratio * cfg.length_m, count=3)
    ours = modes.contact_frequencies(cfg, ratio * cfg.length_m, 3)
    np.testing.assert_allclose(ours, reference, rtol=1e-3)


@pytest.mark.parametrize("ratio", [0.02, 0.1, 0.2625, 0.7834, 0.99])
def test_contact_modes_robust_at_awkward_ratios(cfg, fe, ratio):
    reference = fe.frequencies(pin_at=ratio * cfg.length_m, count=3)
    np.testing.assert_allclose(
        modes.contact_frequencies(cfg, ratio * cfg.length_m, 3), reference, rtol=1e-3
    )


def test_clamped_pinned_limit():
    # λ = 1: tan βL = tanh βL, first root 3.9266 (textbook clamped–pinned beam)
    root = modes.contact_mode_roots(1.0, 1)[0]
    assert root == pytest.approx(3.9266, abs=1e-4)
    assert math.tan(root) == pytest.approx(math.tanh(root), abs=1e-9)


def test_free_cantilever_matches_fe_and_closed_form(cfg, fe):
    np.testing.assert_allclose(
        modes.free_cantilever_frequencies(cfg, 3), fe.frequencies(None, 3), rtol=1e-6
    )
    roots = modes.free_cantilever_roots(3)
    np.testing.assert_allclose(1 + np.cos(roots) * np.cosh(roots), 0.0, atol=1e-9)
    np.testing.assert_allclose(roots, [1.8751, 4.6941, 7.8548], atol=1e-4)


def test_prototype_first_mode_range_matches_paper(cfg):
    lo, hi, lam = modes.first_mode_range(cfg, 0.3, 1.0)
    assert lo == pytest.approx(116.2, abs=0.5)
    assert hi == pytest.approx(427.3, abs=0.5)
    # the maximum is where the pin sits on the node of the second free mode
    assert hi == pytest.approx(modes.free_cantilever_frequencies(cfg, 2)[1], rel=1e-6)
    assert 0.77 < lam < 0.80


def test_contact_modes_interlace_with_free_modes(cfg):
    free = modes.free_cantilever_frequencies(cfg, 4)
    for ratio in np.linspace(0.05, 1.0, 20):
        w = modes.contact_frequencies(cfg, ratio * cfg.length_m, 3)
        assert np.all(w >= free[:3] * (1 - 1e-9))
        assert np.all(w <= free[1:] * (1 + 1e-9))


def test_printed_equation_3_does_not_give_the_papers_frequency(cfg):
    # docs/theory.md §3: the paper's eq. (3) as printed has its first root near 215 rad/s at λ = 0.3
    grid = np.linspace(0.5, 6.0, 4000)
    values = np.array([modes.printed_equation_3(u, 0.3) for u in grid])
    first = grid[np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]]
    w = first**2 * modes.frequency_scale_rad_s(cfg)
    assert w == pytest.approx(215, abs=5)
    assert abs(w - 116.3) > 50


def test_recommended_cutoff_is_papers_choice(cfg):
    # paper V: 15 rad/s, "about seven times lower" than the bottom of the range
    assert modes.recommended_cutoff_rad_s(cfg) == pytest.approx(15.0, rel=0.05)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.01, math.nan])
def test_ratio_outside_domain_is_an_error(bad):
    with pytest.raises(ModelError, match="λ"):
        modes.contact_mode_roots(bad)
