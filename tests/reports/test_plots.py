"""Figures of the notebooks' steps (armtrack.reports.plots)."""

import numpy as np
import numpy.testing as npt

from armtrack.reports import plots


def test_lambda_regression_draws_the_fitted_slope():
    t = np.arange(200) / 25.0
    sb_rate = np.column_stack([np.sin(t), np.cos(t), np.sin(2 * t)])
    lam = np.array([0.5, -0.2, 1.0])
    fig = plots.lambda_regression(t, lam * sb_rate, sb_rate, lam)
    scatter_axes = fig.axes[:3]
    for k, ax in enumerate(scatter_axes):
        x, y = ax.lines[1].get_data()  # the slope line through the origin
        npt.assert_allclose(np.asarray(y), lam[k] * np.asarray(x))
    # a perfect fit leaves no residual
    for ax in fig.axes[3:]:
        npt.assert_allclose(ax.lines[0].get_ydata(), 0.0, atol=1e-12)
