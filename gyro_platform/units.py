"""
Angles as engineers read them: the unit chosen for the magnitude (arcsec, arcmin, degrees).

Used by every command and log line that prints or plots an angle, so that a tilt of 2e-6 rad
reads ``0.41 arcsec`` and a 53° swing ``53 deg``, not ``3216.6881 arcmin``.
"""
from __future__ import annotations

import math

ARCSEC = math.pi / (180 * 3600)  # rad
ARCMIN = 60 * ARCSEC
DEGREE = math.radians(1.0)


def tilt_unit(largest: float) -> tuple[str, float]:
    """Return (unit name, radians per unit) that suits angles up to ``largest`` rad."""
    if largest < 60 * ARCSEC:
        return 'arcsec', ARCSEC
    if largest < DEGREE:
        return 'arcmin', ARCMIN
    return 'deg', DEGREE


def angle_text(rad: float, digits: int = 3) -> str:
    """Return ``rad`` as '<value> <unit>' in the unit that suits its magnitude."""
    unit, scale = tilt_unit(abs(rad))
    return f'{rad / scale:.{digits}g} {unit}'
