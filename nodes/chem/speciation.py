"""Acid–base speciation: [H+] from the charge balance, per cell, vectorised (DESIGN 9.2).

Each column of a totals array is one species of the table, in mol/L of the compound as added.
Its forms f = 0..n (most protonated first) lose one proton each, with charges z_f = z_0 - f, so
the fraction of form f at h = [H+] is

    alpha_f = h^(n-f) K_1 ... K_f / sum_g h^(n-g) K_1 ... K_g

and electroneutrality, with water's autoionisation ([OH-] = Kw / h), is

    F(x) = h - Kw / h + sum_s C_s (z_0,s - <f>_s) = 0,    x = log10 h.

F rises with x (each species' mean charge rises as it takes protons back), so the root is
unique: dF/dx = ln 10 (h + Kw / h + sum_s C_s Var_s(f)) > 0. It is found by Newton on x,
safeguarded by bisection inside a bracket that always holds the root. From the last tick's
root, Newton on F crawls (at most 0.43 pH a step where water's h or Kw / h holds the slope) or
overshoots (across neutral) where the root is pH units away: base landing in acid. So the first
step there is the water step instead: the root of h - Kw / h + Q = 0 with the species' charge Q
held at x's, exact when only strong acids and bases are dissolved; taken where Newton's step
is longer than a pH unit or water holds more than half of dF/dx. Later steps are Newton's: the
water step ignores how the charge moves, which near a buffer sends it back across the root.
Ideal solutions: concentrations stand for activities (no ionic-strength correction).

Pure numpy.
"""

from __future__ import annotations

import numpy as np

from .species import Species

LN10 = float(np.log(10.0))
#: pKw of pure water, CRC Handbook of Chemistry and Physics ('Ion product of water substance'),
#: interpolated between these temperatures (°C). The species' pKa are their 25 °C values.
PKW_TABLE = ((0.0, 14.944), (10.0, 14.535), (20.0, 14.167), (25.0, 13.995), (30.0, 13.833), (40.0, 13.535),
             (50.0, 13.262), (60.0, 13.017))  # fmt: skip
X_LOW, X_HIGH = -18.0, 4.0  # log10 [H+]: pH -4 to 18 holds every liquid the lab can mix
TOL = 1e-12  # |dx| at which a cell has converged (pH units)
MAX_ITERATIONS = 100
FAR = 1.0  # pH units: a longer first Newton step is replaced by the water step (see the module docstring)


def pkw(temperature_c: float) -> float:
    """pKw at ``temperature_c`` (0 to 60 °C)."""
    t, p = np.array(PKW_TABLE).T
    if not t[0] <= temperature_c <= t[-1]:
        raise ValueError(f"temperature_c: {temperature_c} is outside {t[0]:g} to {t[-1]:g} °C")
    return float(np.interp(temperature_c, t, p))


class Speciation:
    """The equilibrium of a list of species (the columns of every totals array given).

    Parameters
    ----------
    species : sequence of Species
    temperature_c : float
        Sets Kw (see `pkw`).
    """

    def __init__(self, species: list[Species], temperature_c: float = 25.0) -> None:
        self.species = list(species)
        self.kw = 10.0 ** -pkw(temperature_c)
        self.top_charge = np.array([s.forms[0].charge for s in self.species], dtype=np.float64)  # (S,)
        width = max(len(s.forms) for s in self.species) if self.species else 1
        # log10 of K_1 ... K_f per species and form; forms a species lacks get -inf (alpha 0)
        self.log_k = np.full((len(self.species), width), -np.inf)  # (S, Fmax)
        for i, s in enumerate(self.species):
            self.log_k[i, : len(s.forms)] = -np.concatenate([[0.0], np.cumsum(s.pka)])
        self.lost = np.arange(width, dtype=np.float64)  # f: protons lost by form f
        self.depth = np.array([len(s.forms) - 1 for s in self.species], dtype=np.float64)  # n per species
        # ln of form f's term is ln 10 ((n - f) x + log K_1...K_f): its slope and offset (Fmax, S, 1)
        self._slope = (LN10 * (self.depth[None, :] - self.lost[:, None]))[:, :, None]
        self._offset = (LN10 * self.log_k.T)[:, :, None]
        self._powers = np.stack([self.lost, self.lost**2])  # (2, Fmax): f and f^2, for <f> and <f^2>
        # a species of one form (a strong acid or base, a dye) adds a fixed charge: the balance
        # sums its C_s z_0 once per solve, and the forms' terms are of the others alone
        self._weak = np.flatnonzero(self.depth > 0)
        self._fixed_charge = np.where(self.depth > 0, 0.0, self.top_charge)  # (S,)
        self._weak_terms = self._slope[:, self._weak], self._offset[:, self._weak]

    def fractions(self, x: np.ndarray) -> np.ndarray:
        """alpha (cells, S, Fmax) at log10 [H+] = ``x`` (cells,); 0 for forms a species lacks."""
        return self._alpha(np.asarray(x, dtype=np.float64), self._slope, self._offset).transpose(2, 1, 0)

    @staticmethod
    def _alpha(x: np.ndarray, slope: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """alpha (Fmax, S', cells) at ``x`` (cells,) of the species of ``slope`` and ``offset``
        (Fmax, S', 1): cells last, so that the sums over forms are whole-array adds (numpy
        reduces a short last axis slowly), and exp for 10**, which it vectorises."""
        log_terms = slope * x + offset
        log_terms -= log_terms.max(axis=0)
        terms = np.exp(log_terms, out=log_terms)
        return terms / terms.sum(axis=0)

    def balance(self, x: np.ndarray, totals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F(x) and dF/dx (cells,) for ``totals`` (cells, S) mol/L (see the module docstring)."""
        _, f, df = self._terms(x, *self._split(totals))
        return f, df

    def response(self, totals: np.ndarray, x: np.ndarray) -> np.ndarray:
        """dx/dC (cells, S) per mol/L at the root ``x`` (cells,) of ``totals`` (cells, S): how
        far log10 [H+] moves as each species is added (-dF/dC_s / dF/dx, C_s's coefficient in
        F being its charge z_0 - <f>)."""
        charge, _, df = self._terms(x, *self._split(totals))
        response = np.multiply.outer(-1.0 / df, self.top_charge)  # a species of one form: z_0
        response[:, self._weak] = -(charge / df).T
        return response

    def _split(self, totals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``totals`` (cells, S) as (the weak species' (cells, W), the others' charge (cells,))."""
        return totals[:, self._weak], totals @ self._fixed_charge

    def _terms(self, x: np.ndarray, weak: np.ndarray, fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The weak species' mean charge z_0 - <f> (W, cells), F and dF/dx (cells,) at ``x``
        (cells,), for the weak species' totals (cells, W) and the others' charge (cells,)."""
        charge, var = self._moments(x)
        h = np.exp(LN10 * x)
        water = self.kw / h
        f = h - water + fixed + np.einsum("cs,sc->c", weak, charge)
        return charge, f, LN10 * (h + water + np.einsum("cs,sc->c", weak, var))

    def _moments(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The weak species' mean charge z_0 - <f> and variance of f (W, cells) at ``x`` (cells,)."""
        mean, square = np.einsum("fsc,kf->ksc", self._alpha(x, *self._weak_terms), self._powers)  # <f>, <f^2>
        return self.top_charge[self._weak, None] - mean, np.maximum(square - mean * mean, 0.0)

    def _water_step(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        """log10 h where h - Kw / h + Q = 0, Q = F(x) - (h - Kw / h) the species' charge at
        ``x`` held."""
        h = np.exp(LN10 * x)
        charge = f - (h - self.kw / h)
        root = np.sqrt(charge * charge + 4.0 * self.kw)
        h_root = np.where(charge > 0, 2.0 * self.kw / (root + charge), 0.5 * (root - charge))  # no cancellation
        return np.log10(np.maximum(h_root, 10.0**X_LOW))

    def solve(self, totals: np.ndarray, guess: np.ndarray | None = None, tol: float = TOL) -> np.ndarray:
        """log10 [H+] (cells,) for ``totals`` (cells, S) mol/L, each cell to ``tol``; ``guess``
        (cells,) starts Newton there (the last tick's answer), else at pH 7."""
        totals = np.atleast_2d(np.asarray(totals, dtype=np.float64))
        cells = len(totals)
        x = np.full(cells, -7.0) if guess is None else np.clip(np.asarray(guess, dtype=np.float64), X_LOW, X_HIGH)
        # the cells not done yet, each with its point, its totals and its bracket
        todo, at, low, high = np.arange(cells), x.copy(), np.full(cells, X_LOW), np.full(cells, X_HIGH)
        weak, fixed = self._split(totals)
        for iteration in range(MAX_ITERATIONS):
            _, f, df = self._terms(at, weak, fixed)
            below = f < 0
            low, high = np.where(below, at, low), np.where(below, high, at)
            step = at - f / df
            if iteration == 0:  # from the last tick's root: where water holds most of dF/dx, or far
                h = np.exp(LN10 * at)
                far = ~(np.abs(step - at) <= FAR) | (LN10 * (h + self.kw / h) > 0.5 * df)  # NaN too
                step[far] = self._water_step(at[far], f[far])
            # A step within tol is taken (to the bracket): the root is that near, and a cell started
            # at its root would otherwise bisect the whole bracket for a round-off's overshoot.
            inside = (step >= low) & (step <= high) | (np.abs(step - at) < tol)  # a bound itself may be the root
            new = np.where(inside, np.clip(step, low, high), 0.5 * (low + high))
            x[todo] = new
            going = ~(np.abs(new - at) < tol)  # NaN: not done
            if not going.any():
                break
            todo, at, weak, fixed = todo[going], new[going], weak[going], fixed[going]
            low, high = low[going], high[going]
        return x

    def ph(self, totals: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """pH (cells,) of ``totals`` (cells, S) mol/L."""
        return -self.solve(totals, None if guess is None else -np.asarray(guess))

    def forms(self, totals: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Concentration (cells, S, Fmax) mol/L of every form at log10 [H+] = ``x`` (cells,)."""
        return np.atleast_2d(np.asarray(totals, dtype=np.float64))[:, :, None] * self.fractions(x)
