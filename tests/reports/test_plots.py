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


def _arm(duration: float, fs: float = 10.0):
    """A tracked arm and its reference: errors of 1 cm along x on every joint in the first
    half, 2 cm in the second; flexion off by 1 deg, then 3 deg."""
    time = np.arange(int(duration * fs)) / fs
    late = (time >= duration / 2)[:, None]
    reference = {j: np.column_stack([np.sin(time), np.cos(time), time]) for j in
                 ("wrist", "elbow", "shoulder")}
    tracked = {j: p + np.where(late, [0.02, 0, 0], [0.01, 0, 0]) for j, p in reference.items()}
    reference["elbow_flexion"] = 40 + 30 * np.sin(time)
    tracked["elbow_flexion"] = reference["elbow_flexion"] + np.where(late[:, 0], 3.0, 1.0)
    return time, tracked, reference


def test_traces_draw_a_long_recording_s_first_minute_and_a_short_one_whole():
    time, tracked, reference = _arm(3600.0)
    figure = plots.traces(time, tracked, reference, title="reaching")
    drawn = figure.axes[0].lines[0].get_xdata()
    assert drawn[-1] <= plots.EXCERPT and len(drawn) == int(plots.EXCERPT * 10) + 1
    assert "first 60 s of 3600 s" in figure._suptitle.get_text()
    angles = plots.angle_traces(time, tracked, reference)
    assert angles.axes[0].lines[0].get_xdata()[-1] <= plots.EXCERPT
    time, tracked, reference = _arm(100.0)
    drawn = plots.traces(time, tracked, reference).axes[0].lines[0].get_xdata()
    npt.assert_array_equal(drawn, time)


def test_error_over_time_is_the_rms_of_each_window():
    time, tracked, reference = _arm(200.0)
    figure = plots.error_over_time(time, tracked, reference, windows=20)  # 10-s windows
    positions, angles = figure.axes
    wrist = positions.lines[0]
    npt.assert_allclose(wrist.get_xdata(), 5.0 + 10.0 * np.arange(20))
    npt.assert_allclose(wrist.get_ydata(), np.repeat([1.0, 2.0], 10), atol=1e-9)  # cm
    npt.assert_allclose(angles.lines[0].get_ydata(), np.repeat([1.0, 3.0], 10), atol=1e-9)


def test_elbow_constraint_states_the_rms_where_the_elbow_is_bent():
    """2 deg out of the plane while bent, 10 deg while straight (where the constraint says
    little): the title's RMS counts only the bent samples; a straight arm draws no RMS."""
    time = np.arange(100) / 10.0
    flexion = np.deg2rad(np.where(time < 5.0, 5.0, 60.0))
    misfit = np.deg2rad(np.where(time < 5.0, 10.0, 2.0))
    figure = plots.elbow_constraint(time, misfit, flexion, np.deg2rad(20.0))
    npt.assert_allclose(figure.axes[0].lines[0].get_ydata(), np.rad2deg(misfit))
    assert figure.axes[0].get_title() == "RMS with the elbow bent: 2.0 deg"
    straight = plots.elbow_constraint(time, misfit, np.zeros(100), np.deg2rad(20.0))
    assert straight.axes[0].get_title() == ""


def test_start_window_names_each_sensor_s_x_axis_angle():
    time = np.arange(100) / 25.0
    rates = {"upper_arm": np.zeros((100, 3)), "forearm": np.zeros((100, 3))}
    forces = {name: np.tile([-9.81, 0.0, 0.0], (100, 1)) for name in rates}
    figure = plots.start_window(time, rates, forces, 50,
                                {"upper_arm": np.deg2rad(3.0), "forearm": np.deg2rad(91.0)})
    labels = [line.get_label() for line in figure.axes[0].lines]
    assert labels == ["upper_arm (x axis 3 deg from down)", "forearm (x axis 91 deg from down)"]
    plain = plots.start_window(time, rates, forces, 50)
    assert [line.get_label() for line in plain.axes[0].lines] == ["upper_arm", "forearm"]


def test_joint_angles_leave_the_shoulder_s_plane_out_where_the_arm_hangs():
    time = np.arange(100) / 10.0
    elevation = np.linspace(0.0, 60.0, 100)
    raised = elevation >= 20.0
    angles = {"elbow flexion": 30 + 0 * time, "forearm rotation": 0 * time,
              "shoulder plane of elevation": 75 + 0 * time, "shoulder elevation": elevation,
              "shoulder axial rotation": -80 + 0 * time}
    figure = plots.joint_angles(time, angles, raised, title="left arm")
    elbow, shoulder = figure.axes
    assert [line.get_label() for line in elbow.lines] == ["elbow flexion", "forearm rotation"]
    drawn = {line.get_label(): np.asarray(line.get_ydata()) for line in shoulder.lines}
    for name in ("shoulder plane of elevation", "shoulder axial rotation"):
        npt.assert_array_equal(np.isnan(drawn[name]), ~raised)
    npt.assert_allclose(drawn["shoulder elevation"], elevation)  # drawn throughout
    assert len(shoulder.collections) == 1  # the hanging stretch shaded
    assert figure._suptitle.get_text() == "left arm"


def test_repetition_and_range_figures_draw_a_panel_per_angle():
    import pandas as pd

    from armtrack.reports import plots

    table = pd.DataFrame({"repetition": [1, 2, 1, 2], "angle": ["elbow flexion"] * 2
                          + ["forearm rotation"] * 2, "range": [90.0, 88.0, 5.0, 6.0]})
    figure = plots.repetition_ranges(table, title="reaching")
    assert [ax.get_title() for ax in figure.axes] == ["elbow flexion", "forearm rotation"]
    assert figure.axes[0].get_ylim()[0] == 0.0  # a range from 0 deg
    assert plots.repetition_ranges(table.iloc[:0]) is None
    ranges = pd.DataFrame({"angle": ["elbow_flexion"] * 3, "imu_range": [90.0, 91.0, np.nan],
                           "optical_range": [91.0, 91.5, 90.0],
                           "difference": [-1.0, -0.5, np.nan]})
    figure = plots.cycle_ranges(ranges)
    assert [ax.get_title() for ax in figure.axes] == ["elbow flexion: 2 repetitions"]
    assert plots.cycle_ranges(ranges.iloc[2:]) is None  # no repetition with a range
