"""Colour from what is dissolved: Beer–Lambert, the CIE 1931 observer, D65 (DESIGN 9.2).

Light of D65 crosses ``path_cm`` of the liquid: T(lambda) = 10^(-sum_f eps_f(lambda) c_f l).
What comes out is seen by the CIE 1931 2° standard observer, XYZ normalised so that clear
water (T = 1) has Y = 1, and given as linear sRGB (D65 is sRGB's white: no adaptation), the
colours the renderer already draws. colour-science provides the observer, the illuminant and
the sRGB matrix; per cell it is one matrix product over 10 nm bins, 360 to 830 nm.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from .species import Species

WAVELENGTHS_NM = np.arange(360.0, 831.0, 10.0)  # (W,): the CIE 1931 tables' range, in 10 nm bins
LN10 = float(np.log(10.0))
SIGMA_PER_FWHM = 1.0 / (2.0 * np.sqrt(2.0 * np.log(2.0)))


def epsilon(form_bands, wavelengths: np.ndarray = WAVELENGTHS_NM) -> np.ndarray:
    """A form's molar absorptivity (W,) L/(mol cm): its Gaussian bands summed."""
    out = np.zeros_like(wavelengths)
    for band in form_bands:
        sigma = band.fwhm_nm * SIGMA_PER_FWHM
        out += band.epsilon * np.exp(-0.5 * ((wavelengths - band.peak_nm) / sigma) ** 2)
    return out


@cache
def observer() -> tuple[np.ndarray, np.ndarray]:
    """(W, 3) weights taking T(lambda) to XYZ (D65 and the CIE 1931 functions as ASTM E2022
    weighting factors for 10 nm bins, which fold in what a coarser step leaves out; Y of T = 1
    is 1), and the (3, 3) XYZ -> linear sRGB matrix."""
    import colour

    every_nm = colour.SpectralShape(WAVELENGTHS_NM[0], WAVELENGTHS_NM[-1], 1)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(every_nm)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(every_nm)
    bins = colour.SpectralShape(WAVELENGTHS_NM[0], WAVELENGTHS_NM[-1], WAVELENGTHS_NM[1] - WAVELENGTHS_NM[0])
    weights = colour.colorimetry.tristimulus_weighting_factors_ASTME2022(cmfs, d65, bins)
    return weights / weights[:, 1].sum(), np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB)


class Optics:
    """The colour of solutions of a list of species (the forms' layout of `Speciation`).

    ``path_cm``: the optical path l, cm.
    """

    def __init__(self, species: list[Species], path_cm: float = 1.0) -> None:
        width = max(len(s.forms) for s in species) if species else 1
        self.eps = np.zeros((len(species), width, len(WAVELENGTHS_NM)))  # (S, Fmax, W)
        for i, s in enumerate(species):
            for j, form in enumerate(s.forms):
                self.eps[i, j] = epsilon(form.bands)
        self.path_cm = float(path_cm)
        self.weights, to_rgb = observer()
        # ln 10 * l * eps (A, W) of the A forms that absorb (of S * Fmax), and the observer's
        # weights, in float32: acids and bases absorb nothing, and most forms are theirs
        per_form = self.eps.reshape(-1, self.eps.shape[-1])
        self._absorbing = np.flatnonzero(per_form.any(axis=1))
        self._eps_per_form = (LN10 * self.path_cm * per_form[self._absorbing]).astype(np.float32)
        self._weights32 = self.weights.astype(np.float32)
        # Scaled so that clear water is white exactly: summed over bins, D65 through the
        # observer lands about 1e-4 off sRGB's white, which would tint every painted colour.
        self.to_rgb = to_rgb / (self.weights.sum(axis=0) @ to_rgb.T)[:, None]

    def xyz(self, forms: np.ndarray) -> np.ndarray:
        """XYZ (cells, 3) of light through ``forms`` (cells, S, Fmax) mol/L.

        In float32, whose exp numpy vectorises (a tenth of float64's cost, and 1e-7 of an
        image's 1/255 steps)."""
        cells = np.asarray(forms).reshape(len(forms), -1)[:, self._absorbing].astype(np.float32)
        absorbance = cells @ self._eps_per_form  # (cells, W): optical depth, ln units
        return np.exp(-absorbance, out=absorbance) @ self._weights32

    def rgb(self, forms: np.ndarray) -> np.ndarray:
        """Linear sRGB (cells, 3) in [0, 1] (clipped: a saturated dye can lie outside sRGB);
        clear water is (1, 1, 1)."""
        return np.clip(self.xyz(forms) @ self.to_rgb.T, 0.0, 1.0)
