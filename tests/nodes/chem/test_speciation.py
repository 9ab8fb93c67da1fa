"""Speciation against analytic references: strong acid and base in closed form, a weak acid or
base with a strong one as the positive root of the charge balance's cubic (numpy.roots)."""

from __future__ import annotations

import numpy as np
import pytest

from liquidlab.nodes.chem.speciation import Speciation, pkw
from liquidlab.nodes.chem.species import table

KW = 10**-13.995  # CRC, 25 °C


def speciation(*keys: str) -> Speciation:
    return Speciation([table().species[k] for k in keys])


def strong(ca: float, cb: float) -> float:
    """pH of a strong acid ``ca`` and a strong base ``cb`` (mol/L): h - Kw/h = ca - cb, solved
    (in base, in the form without cancellation)."""
    d = ca - cb
    root = np.sqrt(d * d + 4 * KW)
    return -np.log10((d + root) / 2 if d >= 0 else 2 * KW / (root - d))


def weak_acid_with_base(c: float, pka: float, na: float, cl: float = 0.0) -> float:
    """pH of a monoprotic acid HA (total ``c``, its pKa) with cations ``na`` and anions ``cl``
    of strong electrolytes: h + na = Kw/h + cl + c Ka/(Ka + h), times h (Ka + h)."""
    ka, q = 10**-pka, na - cl
    roots = np.roots([1.0, ka + q, q * ka - KW - c * ka, -KW * ka])
    h = max(r.real for r in roots if abs(r.imag) < 1e-20 and r.real > 0)
    return -np.log10(h)


@pytest.mark.parametrize("added_ml", [0.0, 12.5, 24.9, 25.0, 25.1, 30.0])
def test_25_ml_of_hcl_titrated_with_naoh_gives_the_analytic_ph(added_ml):
    total = 25.0 + added_ml
    ca, cb = 0.1 * 25.0 / total, 0.1 * added_ml / total
    ph = speciation("HCl", "NaOH").ph(np.array([[ca, cb]]))[0]
    assert ph == pytest.approx(strong(ca, cb), abs=1e-9)
    expected = {0.0: 1.0, 12.5: 1.477, 24.9: 3.698, 25.0: 6.998, 25.1: 10.295, 30.0: 11.954}[added_ml]
    assert ph == pytest.approx(expected, abs=0.01)


def test_acetic_acid_half_neutralised_is_at_its_pka():
    c, na = 0.1 * 25 / 37.5, 0.1 * 12.5 / 37.5  # 25 mL of 0.1 M, 12.5 mL of 0.1 M NaOH
    ph = speciation("CH3COOH", "NaOH").ph(np.array([[c, na]]))[0]
    assert ph == pytest.approx(weak_acid_with_base(c, 4.76, na), abs=1e-9)
    assert ph == pytest.approx(4.76, abs=0.01)


def test_ammonia_half_neutralised_is_at_the_pka_of_ammonium():
    c, cl = 0.1 * 25 / 37.5, 0.1 * 12.5 / 37.5  # NH3 is the base of NH4+ (pKa 9.25)
    ph = speciation("NH3", "HCl").ph(np.array([[c, cl]]))[0]
    # NH4+ / NH3 is HA / A- with one more positive charge: the same cubic with c as cations
    assert ph == pytest.approx(weak_acid_with_base(c, 9.25, na=c, cl=cl), abs=1e-9)
    assert ph == pytest.approx(9.25, abs=0.01)


def test_every_cell_of_a_random_mix_satisfies_the_charge_balance():
    """Many species at once, concentrations over ten decades: the residual is what the 1e-12
    tolerance on log10 [H+] leaves, and a start from the answer (last tick's) gives it back."""
    s = speciation("HCl", "NaOH", "CH3COOH", "NH3", "BTB", "phenolphthalein", "methyl_orange")
    rng = np.random.default_rng(1)
    totals = 10.0 ** rng.uniform(-10, 0, size=(2000, 7)) * (rng.random((2000, 7)) < 0.7)
    x = s.solve(totals)
    f, _ = s.balance(x, totals)
    scale = totals.sum(axis=1) + 10.0**x + KW / 10.0**x
    assert np.abs(f / scale).max() < 1e-11
    np.testing.assert_allclose(s.solve(totals, guess=x), x, atol=1e-12)
    assert (-x).min() > -1.5 and (-x).max() < 14.5


def test_pure_water_is_neutral_at_every_temperature_and_kw_follows_the_table():
    s = speciation("HCl")
    for t_c, pkw_c in ((0.0, 14.944), (25.0, 13.995), (60.0, 13.017)):
        assert pkw(t_c) == pkw_c
        ph = Speciation(s.species, temperature_c=t_c).ph(np.zeros((1, 1)))[0]
        assert ph == pytest.approx(pkw_c / 2, abs=1e-9)
    with pytest.raises(ValueError, match="temperature_c"):
        pkw(90.0)


def test_the_response_of_the_root_is_its_derivative_by_finite_differences():
    s = speciation("HCl", "NaOH", "CH3COOH", "BTB")
    rng = np.random.default_rng(2)
    totals = 10.0 ** rng.uniform(-6, -1, size=(200, 4))
    x = s.solve(totals)
    response = s.response(totals, x)  # (cells, S)
    for k in range(4):
        step = np.zeros(4)
        step[k] = 1e-6 * totals[:, k].mean()
        central = (s.solve(totals + step) - s.solve(totals - step)) / (2 * step[k])
        np.testing.assert_allclose(response[:, k], central, rtol=1e-4, atol=1e-6 * np.abs(central).max())


def test_a_cell_that_crosses_neutral_converges_in_a_few_steps():
    """Base landing in acid (or acid in base) moves a cell's pH across neutral in one tick:
    from its last pH the step that holds the species' charge solves water's part at once."""
    s = speciation("HCl", "NaOH", "BTB")
    evaluations = []
    terms = s._terms
    s._terms = lambda x, *rest: evaluations.append(len(x)) or terms(x, *rest)  # type: ignore[method-assign]
    for guess_ph, totals in ((2.0, [0.0, 0.01, 4e-5]), (12.0, [0.01, 0.0, 4e-5]), (2.2, [0.0047, 0.0202, 4e-5])):
        evaluations.clear()
        x = s.solve(np.array([totals]), np.array([-guess_ph]), tol=1e-10)
        passes = len(evaluations)
        f, _ = s.balance(x, np.array([totals]))
        assert abs(f[0]) < 1e-12 and abs(-x[0] - guess_ph) > 8
        assert 1 <= passes <= 5, f"from pH {guess_ph:g}: {passes} passes"


def test_a_cell_started_at_its_root_is_done_in_one_pass():
    """A cell solved again that barely moved starts at (or within round-off of) its root: its
    Newton step, however small, may leave the bracket by a round-off, and bisecting the whole
    bracket from there took a dozen passes."""
    s = speciation("HCl", "NaOH", "BTB", "CH3COOH")
    rng = np.random.default_rng(3)
    totals = rng.uniform(0.0, 0.01, size=(400, 4)) * [1.0, 1.0, 0.004, 1.0]
    roots = s.solve(totals, tol=1e-13)
    evaluations = []
    terms = s._terms
    s._terms = lambda x, *rest: evaluations.append(len(x)) or terms(x, *rest)  # type: ignore[method-assign]
    x = s.solve(totals, roots, tol=1e-3)
    assert len(evaluations) == 1, f"{len(evaluations)} passes"
    assert np.abs(x - roots).max() < 1e-3
