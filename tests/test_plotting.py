"""drake_dmp.plotting: the figures are made without pyplot and their axes carry the data given
(line data and image arrays are checked, not pixels)."""

import numpy as np
import pytest

from drake_dmp import plotting


def test_figure_is_not_registered_with_pyplot():
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = plotting.figure(figsize=(3, 2))
    assert type(fig).__name__ == "Figure" and tuple(fig.get_size_inches()) == (3.0, 2.0)
    assert plt.get_fignums() == before


def test_box_edges_are_the_twelve_unit_length_edges():
    edges = plotting.box_edges([0, 0, 0], [1, 2, 3])
    assert edges.shape == (12, 2, 3)
    lengths = np.sort(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1))
    np.testing.assert_allclose(lengths, [1] * 4 + [2] * 4 + [3] * 4)


def test_paths_3d_with_boxes_and_equal_scales():
    fig = plotting.figure()
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    a = np.column_stack([np.linspace(0, 0.2, 5), np.zeros(5), np.zeros(5)])
    b = a + [0, 0.1, 0.05]
    lines = plotting.plot_paths_3d(ax, [a, b], boxes=[([0, 0, 0], [0.1, 0.1, 0.1])], color="r", label="demo")
    assert len(lines) == 2 and len(ax.lines) == 2 + 12  # two paths, twelve box edges
    x, y, z = lines[1].get_data_3d()
    np.testing.assert_array_equal(np.column_stack([x, y, z]), b)
    assert lines[0].get_label() == "demo" and lines[1].get_label().startswith("_")
    # Equal scales around the paths and the box: half-width 0.1 m on every axis.
    for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim()):
        assert lim[1] - lim[0] == pytest.approx(0.2)
    assert ax.get_xlim() == pytest.approx((0.0, 0.2))
    with pytest.raises(ValueError, match="no paths"):
        plotting.plot_paths_3d(ax, [])


def test_paths_2d_project_on_the_given_axes():
    fig = plotting.figure()
    ax = fig.add_subplot(1, 1, 1)
    p = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    (line,) = plotting.plot_paths_2d(ax, [p], axes=(0, 2), boxes=[([0, 0, 0], [1, 1, 1])])
    np.testing.assert_array_equal(line.get_xdata(), [0.1, 0.4])
    np.testing.assert_array_equal(line.get_ydata(), [0.3, 0.6])
    box = ax.lines[1]
    np.testing.assert_array_equal(box.get_xdata(), [0, 1, 1, 0, 0])
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "z (m)"


def test_intervals_and_joint_trajectories_with_mode_shading():
    t = np.arange(10) * 0.1
    mode = np.array([0, 1, 1, 0, 0, 1, 1, 1, 0, 1])
    np.testing.assert_allclose(plotting.intervals(t, mode > 0.5), [(0.1, 0.3), (0.5, 0.8), (0.9, 0.9)])
    assert plotting.intervals(t, np.zeros(10)) == []
    with pytest.raises(ValueError, match="one length"):
        plotting.intervals(t, mode[:-1])
    fig = plotting.figure()
    ax = fig.add_subplot(1, 1, 1)
    q = np.column_stack([np.linspace(0, np.pi / 2, 10), -np.linspace(0, np.pi, 10)])
    lines = plotting.plot_joints(ax, t, q, shade=mode > 0.5, shade_label="LOW", names=["j1", "j2"])
    assert [line.get_label() for line in lines] == ["j1", "j2"]
    np.testing.assert_allclose(lines[0].get_ydata(), np.linspace(0, 90, 10))
    np.testing.assert_allclose(lines[1].get_ydata(), -np.linspace(0, 180, 10))
    assert len(ax.patches) == 3 and ax.patches[0].get_label() == "LOW"
    assert ax.get_ylabel() == "joints (deg)"
    with pytest.raises(ValueError, match="n = 10"):
        plotting.plot_joints(ax, t, q[:5])


def test_xyz_components_in_fixed_colours():
    fig = plotting.figure()
    ax = fig.add_subplot(1, 1, 1)
    t = np.linspace(0, 1, 4)
    p = np.arange(12.0).reshape(4, 3)
    lines = plotting.plot_xyz(ax, t, p, label="object", ls="--")
    assert [line.get_label() for line in lines] == ["object x", "object y", "object z"]
    assert [line.get_color() for line in lines] == list(plotting.XYZ_COLORS)
    np.testing.assert_array_equal(lines[2].get_ydata(), p[:, 2])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        plotting.plot_xyz(ax, t, p[:, :2])


def test_error_maps_place_each_grid_value_in_its_plane_image():
    xs, ys, zs = np.array([0.0, 0.1]), np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.1, 0.2, 0.3])
    grid = np.array([[x, y, z] for x in xs for y in ys for z in zs])
    learned = 1e-3 * (grid[:, 1] * 10 + grid[:, 2] * 100)  # mm = 10 y + 100 z (grid in m)
    fig = plotting.error_maps({"learned": learned, "not learned": 2 * learned}, grid, plane_axis=0, row_axis=2,
                              col_axis=1, vmax=70.0)
    axes = [ax for ax in fig.axes if ax.images]
    assert len(axes) == 4  # 2 rows (errors) x 2 planes
    img = axes[1].images[0].get_array()  # learned, plane x = 0.1
    assert img.shape == (4, 3)  # rows z, columns y
    np.testing.assert_allclose(img[3, 2], 1e3 * 1e-3 * (0.2 * 10 + 0.3 * 100))
    np.testing.assert_allclose(np.asarray(axes[3].images[0].get_array()), 2 * np.asarray(img))
    assert axes[1].images[0].get_clim() == (0, 70.0)
    assert axes[1].get_title() == "learned, x = 0.100"
    # A plane subset and a point missing from the grid (NaN in its image).
    fig = plotting.error_maps({"e": learned[1:]}, grid[1:], plane_axis=0, planes=[0.0], row_axis=2, col_axis=1)
    img = np.ma.filled(fig.axes[0].images[0].get_array(), np.nan)  # matplotlib masks the NaN
    assert np.isnan(img[0, 0]) and img[1, 0] == pytest.approx(10.0)
    with pytest.raises(ValueError, match="one value per grid point"):
        plotting.error_maps({"e": learned[:-1]}, grid, plane_axis=0, row_axis=2, col_axis=1)
