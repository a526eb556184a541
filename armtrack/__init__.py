"""armtrack: upper-limb tracking from two wearable IMUs, validated against optical capture.

Conventions (binding everywhere): world ENU with z up; quaternions ``(w, x, y, z)``,
sensor-to-world; SI units inside (m, s, rad, rad/s, m/s^2, uT); angles for people in deg.
"""

__version__ = "0.1.0"
