"""Units of BIDS-Motion channels and their factors to armtrack's internal units.

Internal units: acceleration m/s^2, angular rate rad/s, magnetic field uT, position m,
orientation quaternions unitless.
"""

from __future__ import annotations

import math

STANDARD_GRAVITY = 9.80665  # m/s^2 per g, by definition

#: internal unit of each BIDS-Motion channel type
INTERNAL_UNITS = {"ACCEL": "m/s^2", "GYRO": "rad/s", "MAGN": "uT", "POS": "m", "ORNT": "n/a",
                  "DELTAQ": "n/a", "DELTAV": "m/s"}

_FACTORS = {
    "ACCEL": {
        "m/s^2": 1.0, "m/s2": 1.0, "m/s**2": 1.0, "m s-2": 1.0, "m*s^-2": 1.0,
        "g": STANDARD_GRAVITY, "mg": STANDARD_GRAVITY * 1e-3,
    },
    "GYRO": {
        "rad/s": 1.0, "rad s-1": 1.0, "rad*s^-1": 1.0,
        "deg/s": math.pi / 180.0, "°/s": math.pi / 180.0, "dps": math.pi / 180.0,
    },
    "MAGN": {
        "t": 1e6, "mt": 1e3, "ut": 1.0, "µt": 1.0, "μt": 1.0, "nt": 1e-3,
        "gauss": 100.0, "g": 100.0, "mgauss": 0.1, "mg": 0.1,
        # normalised field (Xsens MT Manager): only the direction is meaningful
        "a.u.": 1.0, "au": 1.0, "arbitrary": 1.0,
    },
    "POS": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "ORNT": {"n/a": 1.0, "": 1.0, "1": 1.0},
    # a device's own increments over each sample period (Xsens DeltaQ, DeltaV)
    "DELTAQ": {"n/a": 1.0, "": 1.0, "1": 1.0},
    "DELTAV": {"m/s": 1.0, "m s-1": 1.0, "m*s^-1": 1.0},
}

#: channel types whose unit symbols are compared case-insensitively (T vs t is unambiguous)
_CASE_FREE = {"MAGN"}


def unit_factor(channel_type: str, unit: str) -> float:
    """Factor that converts a value in ``unit`` to armtrack's internal unit.

    Parameters
    ----------
    channel_type : str
        BIDS-Motion channel type: ACCEL, GYRO, MAGN, POS or ORNT; or DELTAQ / DELTAV (written
        as MISC channels, see :mod:`armtrack.io.bids`).
    unit : str
        Unit symbol as written in ``_channels.tsv`` (e.g. ``"deg/s"``, ``"g"``, ``"mm"``).

    Returns
    -------
    float
        Multiply a value in ``unit`` by this to get internal units.

    Raises
    ------
    KeyError
        If the unit is not known for that channel type.
    """
    table = _FACTORS[channel_type]
    key = unit.strip()
    if channel_type in _CASE_FREE:
        key = key.lower()
    if key not in table:
        raise KeyError(f"unknown unit {unit!r} for {channel_type} channels "
                       f"(known: {', '.join(sorted(set(_FACTORS[channel_type])))})")
    return table[key]
