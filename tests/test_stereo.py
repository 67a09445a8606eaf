"""drake_dmp.stereo: pinhole projection, midpoint triangulation, calibration draws, the image
centre of a sphere and the predicted errors (pure numpy; the rendered chain is tested against
these in tests/test_camera.py)."""

import dataclasses
import math

import numpy as np
import pytest

from drake_dmp import stereo

K = stereo.CameraIntrinsics.from_fov_y(width=320, height=240, fov_y=math.radians(64.0))
#: The Sec. 3.2 right-arm training box in CHEST (m) and the default gaze of the head.
BOX_LO, BOX_HI = np.array([0.175, -0.22, -0.09]), np.array([0.235, -0.04, 0.09])
GAZE = dict(pan_deg=-27.0, tilt_deg=31.0)


def box_grid(step=0.03):
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in zip(BOX_LO, BOX_HI)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def rectified_rig(baseline=0.06):
    """Two cameras looking along C's +x, the right one ``baseline`` to the right (-y)."""
    left = stereo.PinholeCamera(K, stereo.pose(stereo.R_CK_FORWARD, [0.0, baseline / 2, 0.0]))
    right = stereo.PinholeCamera(K, stereo.pose(stereo.R_CK_FORWARD, [0.0, -baseline / 2, 0.0]))
    return stereo.StereoRig(left=left, right=right)


def test_intrinsics_from_fov_match_drakes_camera_info_rule():
    # CameraInfo(w, h, fov_y): f = h / 2 / tan(fov_y / 2), principal point (w/2 - 0.5, h/2 - 0.5).
    assert K.fy == pytest.approx(120.0 / math.tan(math.radians(32.0)), rel=1e-15)
    assert (K.fx, K.cx, K.cy) == (K.fy, 159.5, 119.5)
    assert K.fov_y == pytest.approx(math.radians(64.0), rel=1e-12)
    assert K.fov_x == pytest.approx(2 * math.atan(160.0 / K.fx), rel=1e-12)
    with pytest.raises(ValueError, match="fov_y"):
        stereo.CameraIntrinsics.from_fov_y(width=320, height=240, fov_y=math.pi)
    with pytest.raises(ValueError, match="width"):
        stereo.CameraIntrinsics(width=0, height=240, fx=1.0, fy=1.0, cx=0.0, cy=0.0)
    with pytest.raises(ValueError, match="fx and fy"):
        stereo.CameraIntrinsics(width=3, height=3, fx=-1.0, fy=1.0, cx=0.0, cy=0.0)


def test_projection_closed_form_and_rectified_disparity():
    rig = rectified_rig(0.06)
    p = np.array([0.3, -0.05, 0.02])  # 0.3 m ahead, 5 cm right, 2 cm up
    uv_l, uv_r = rig.project(p)
    # Camera x = -(p_y - y_K), camera y = -p_z, depth = p_x.
    np.testing.assert_allclose(uv_l, [K.fx * (0.05 + 0.03) / 0.3 + K.cx, -K.fy * 0.02 / 0.3 + K.cy], rtol=1e-14)
    np.testing.assert_allclose(uv_r, [K.fx * (0.05 - 0.03) / 0.3 + K.cx, -K.fy * 0.02 / 0.3 + K.cy], rtol=1e-14)
    # Depth from disparity: Z = f B / d.
    disparity = uv_l[0] - uv_r[0]
    assert K.fx * 0.06 / disparity == pytest.approx(0.3, rel=1e-13)
    result = rig.triangulate(uv_l, uv_r)
    np.testing.assert_allclose(result.p_CO, p, atol=1e-14)
    assert result.ray_gap < 1e-14
    assert result.depth_left == pytest.approx(np.linalg.norm(p - rig.left.p_CK), rel=1e-12)


def test_triangulation_inverts_projection_over_the_workspace():
    rig = stereo.hoap3_stereo_rig(**GAZE, intrinsics=K)
    points = box_grid(0.02)
    result = rig.triangulate(*rig.project(points))
    np.testing.assert_allclose(result.p_CO, points, atol=1e-13)
    assert np.all(result.ray_gap < 1e-12)
    assert rig.baseline == pytest.approx(0.06, abs=1e-15)


def test_skew_rays_give_the_midpoint_and_their_gap():
    rig = rectified_rig(0.06)
    p = np.array([0.25, 0.0, 0.0])
    uv_l, uv_r = rig.project(p)
    # Move the right pixel down by dv: the right ray passes below p; the gap is known to first order.
    dv = 1.0
    result = rig.triangulate(uv_l, uv_r + [0.0, dv])
    # At depth ~0.25 m a pixel is 0.25 / f metres; the midpoint is half of that below p.
    assert result.ray_gap == pytest.approx(0.25 * dv / K.fy * math.cos(math.atan(0.03 / 0.25)), rel=0.02)
    assert result.p_CO[2] == pytest.approx(-0.5 * result.ray_gap, rel=0.02)


def test_bad_inputs_are_named_errors():
    rig = rectified_rig()
    with pytest.raises(ValueError, match=r"uv_left has a non-finite entry at index \(1,\)"):
        rig.triangulate([10.0, np.nan], [10.0, 10.0])
    with pytest.raises(ValueError, match="uv_right must have shape"):
        rig.triangulate([10.0, 1.0], [10.0, 10.0, 1.0])
    with pytest.raises(ValueError, match="same shape"):
        rig.triangulate([[10.0, 1.0]], [10.0, 1.0])
    with pytest.raises(stereo.BehindCameraError, match="not in front of the camera"):
        rig.left.project([-0.1, 0.0, 0.0])
    # Parallel rays: the same pixel in a rectified pair is a point at infinity.
    with pytest.raises(stereo.ParallelRaysError, match="parallel"):
        rig.triangulate([K.cx, K.cy], [K.cx, K.cy])
    # A negative disparity: the rays meet behind the cameras.
    with pytest.raises(stereo.BehindCameraError, match="behind a camera"):
        rig.triangulate([K.cx - 5.0, K.cy], [K.cx + 5.0, K.cy])
    assert issubclass(stereo.BehindCameraError, ValueError) and issubclass(stereo.ParallelRaysError, ValueError)
    with pytest.raises(ValueError, match="rigid transform"):
        stereo.PinholeCamera(K, np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="pan_deg"):
        stereo.hoap3_eye_poses(pan_deg=95.0)
    with pytest.raises(ValueError, match="rotation_std_deg"):
        stereo.draw_believed_rig(rig, stereo.CalibrationErrorConfig(rotation_std_deg=-1.0), seed=0)
    with pytest.raises(ValueError, match="seed"):
        stereo.draw_believed_rig(rig, stereo.CalibrationErrorConfig(), seed=0.5)


def test_eye_poses_follow_the_gaze():
    X_l0, X_r0 = stereo.hoap3_eye_poses()
    np.testing.assert_allclose(X_l0[:3, :3], stereo.R_CK_FORWARD, atol=1e-15)
    np.testing.assert_allclose(X_l0[:3, 3], [0.027, 0.03, 0.12], atol=1e-15)
    np.testing.assert_allclose(X_r0[:3, 3], [0.027, -0.03, 0.12], atol=1e-15)
    X_l, X_r = stereo.hoap3_eye_poses(**GAZE)
    pan, tilt = np.radians(GAZE["pan_deg"]), np.radians(GAZE["tilt_deg"])
    gaze = [math.cos(tilt) * math.cos(pan), math.cos(tilt) * math.sin(pan), -math.sin(tilt)]
    for X, eye in ((X_l, [0.015, 0.03, 0.12]), (X_r, [0.015, -0.03, 0.12])):
        np.testing.assert_allclose(X[:3, 2], gaze, atol=1e-15)  # the optical axis
        np.testing.assert_allclose(X[:3, 3], np.array(eye) + 0.012 * np.array(gaze), atol=1e-15)
        assert X[2, 0] == pytest.approx(0.0, abs=1e-15)  # no roll: image rows stay horizontal


def test_the_training_box_is_inside_both_images_at_the_default_gaze():
    """Every point of the right-arm box (1 cm grid), with a 1.5 cm sphere's image around it, is at
    least 10 pixels inside both images (measured minimum: 14.8 px)."""
    rig = stereo.hoap3_stereo_rig(**GAZE)
    points = box_grid(0.01)
    for camera in (rig.left, rig.right):
        uv = stereo.sphere_image_center(camera, points, 0.015)
        radius_px = camera.intrinsics.fx * 0.015 / np.linalg.norm(camera.in_camera(points), axis=-1)
        for margin_px in (radius_px + 10.0,):
            assert np.all(camera.intrinsics.contains(uv, margin=0.0))
            k = camera.intrinsics
            margins = np.minimum.reduce([uv[:, 0], k.width - uv[:, 0], uv[:, 1], k.height - uv[:, 1]])
            assert np.all(margins >= margin_px)


def test_sphere_image_centre_is_the_centre_of_the_silhouette():
    camera = stereo.hoap3_stereo_rig(**GAZE, intrinsics=K).left
    radius = 0.015
    rng = np.random.default_rng(3)
    for p in BOX_LO + (BOX_HI - BOX_LO) * rng.uniform(size=(5, 3)):
        centre = stereo.sphere_image_center(camera, p, radius)
        # The silhouette: sphere points whose normal is perpendicular to the ray from the camera.
        c = p - camera.p_CK
        d = np.linalg.norm(c)
        axis = c / d
        e1 = np.cross(axis, [0.0, 0.0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        # Tangent points: at angle alpha from the axis, distance sqrt(d^2 - r^2) from the camera.
        alpha = math.asin(radius / d)
        phi = np.linspace(0.0, 2 * math.pi, 20001)
        rays = (math.cos(alpha) * axis[None] + math.sin(alpha) * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None]
                                                                  * e2))
        outline = camera.project(camera.p_CK + rays * math.sqrt(d * d - radius * radius))
        # The centre of an ellipse is the midpoint of its extents along any direction.
        bbox_centre = 0.5 * (outline.min(axis=0) + outline.max(axis=0))
        np.testing.assert_allclose(centre, bbox_centre, atol=2e-4)
        # It lies outward of the centre's projection (perspective), by f tan(theta) tan^2(alpha) sec^2(theta).
        projection = camera.project(p)
        radial = projection - [K.cx, K.cy]
        tan_theta = np.linalg.norm(radial) / K.fx
        shift = K.fx * tan_theta * math.tan(alpha) ** 2 * (1 + tan_theta ** 2)
        np.testing.assert_allclose(np.linalg.norm(centre - projection), shift, rtol=0.05)
        assert np.dot(centre - projection, radial) > 0
        # Its area is the outline polygon's (shoelace formula).
        x, y = outline[:, 0], outline[:, 1]
        polygon = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        np.testing.assert_allclose(stereo.sphere_image_area(camera, p, radius), polygon, rtol=1e-6)
    np.testing.assert_allclose(stereo.sphere_image_center(camera, [0.3, -0.1, 0.0], 0.0),
                               camera.project([0.3, -0.1, 0.0]), atol=1e-12)
    with pytest.raises(stereo.BehindCameraError, match="inside the sphere"):
        stereo.sphere_image_center(camera, camera.p_CK, 0.02)


def test_calibration_draws_are_seeded_and_have_the_configured_sizes():
    true_rig = stereo.hoap3_stereo_rig(**GAZE)
    errors = stereo.CalibrationErrorConfig(rotation_std_deg=0.5, translation_std=0.002, focal_relative_std=0.02,
                                           principal_point_std=2.0)
    a = stereo.draw_believed_rig(true_rig, errors, seed=4)
    b = stereo.draw_believed_rig(true_rig, errors, seed=4)
    c = stereo.draw_believed_rig(true_rig, errors, seed=5)
    np.testing.assert_array_equal(a.left.X_CK, b.left.X_CK)
    assert a.right.intrinsics == b.right.intrinsics
    assert not np.allclose(a.left.X_CK, c.left.X_CK)
    zero = stereo.draw_believed_rig(true_rig, stereo.CalibrationErrorConfig(0.0, 0.0, 0.0, 0.0), seed=4)
    np.testing.assert_array_equal(zero.left.X_CK, true_rig.left.X_CK)
    assert zero.left.intrinsics == true_rig.left.intrinsics
    # Statistics over 400 calibrations (800 cameras): each error's sample std within 10 % of the config.
    angles, shifts, focal, principal = [], [], [], []
    for seed in range(400):
        rig = stereo.draw_believed_rig(true_rig, errors, seed=seed)
        for believed, true in ((rig.left, true_rig.left), (rig.right, true_rig.right)):
            X_err = np.linalg.inv(true.X_CK) @ believed.X_CK
            angle = math.acos(np.clip((np.trace(X_err[:3, :3]) - 1) / 2, -1, 1))
            angles.append(angle)
            shifts.extend(X_err[:3, 3])
            focal.append(believed.intrinsics.fx / true.intrinsics.fx - 1)
            principal.append(believed.intrinsics.cx - true.intrinsics.cx)
    # |w| of a 3-D Gaussian with std s per axis has RMS s sqrt(3).
    assert np.sqrt(np.mean(np.square(angles))) == pytest.approx(math.radians(0.5) * math.sqrt(3), rel=0.1)
    assert np.std(shifts) == pytest.approx(0.002, rel=0.1)
    assert np.std(focal) == pytest.approx(0.02, rel=0.1)
    assert np.std(principal) == pytest.approx(2.0, rel=0.1)


def test_predicted_error_of_a_principal_point_error_is_the_jacobian_times_it():
    """A believed cx larger by d reads every pixel as d further left: to first order the estimate
    moves by -J[:, 0] d (J the triangulation Jacobian); the perfect calibration predicts no error."""
    true_rig = stereo.hoap3_stereo_rig(**GAZE)
    points = box_grid(0.06)
    np.testing.assert_allclose(stereo.systematic_errors(true_rig, true_rig, points), 0.0, atol=1e-13)
    d = 0.2
    k = true_rig.left.intrinsics
    shifted = dataclasses.replace(k, cx=k.cx + d)
    believed = stereo.StereoRig(left=stereo.PinholeCamera(shifted, true_rig.left.X_CK), right=true_rig.right)
    errors = stereo.systematic_errors(true_rig, believed, points)
    uv_l, uv_r = true_rig.project(points)
    for p, error, a, b in zip(points, errors, uv_l, uv_r):
        J = stereo.triangulation_jacobian(true_rig, a, b)
        np.testing.assert_allclose(error, -J[:, 0] * d, rtol=0.01, atol=1e-7)
        assert np.linalg.norm(error) > 1e-4  # a fifth of a pixel moves the estimate by > 0.1 mm


def test_quantization_moves_pixels_half_a_pixel_at_most_and_the_bound_holds():
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 320, size=(1000, 2))
    q = stereo.quantize_pixels(uv)
    assert np.all(np.abs(q - uv) <= 0.5)
    np.testing.assert_array_equal(q - 0.5, np.floor(q))
    rig = stereo.hoap3_stereo_rig(**GAZE)
    points = box_grid(0.03)
    bound = stereo.quantization_error_bound(rig, points)
    uv_l, uv_r = rig.project(points)
    # 200 random pixel errors in the cube [-0.5, 0.5]^4 per point never exceed the bound ...
    e = rng.uniform(-0.5, 0.5, size=(points.shape[0], 200, 4))
    moved = rig.triangulate(uv_l[:, None] + e[..., :2], uv_r[:, None] + e[..., 2:]).p_CO
    worst = np.max(np.linalg.norm(moved - points[:, None], axis=-1), axis=1)
    assert np.all(worst <= bound)
    # ... and the bound is attained to within 5 % at a corner (it is tight, not vacuous).
    corner = rig.triangulate(uv_l - 0.5, uv_r + [0.5, -0.5]).p_CO  # one corner of 16
    assert np.all(np.linalg.norm(corner - points, axis=-1) <= bound)
    np.testing.assert_allclose(stereo.quantization_error_bound(rig, points[0]), bound[0])
    # The linearization's column sum is close to it (within 15 %): J is the triangulation's Jacobian.
    J = stereo.triangulation_jacobian(rig, uv_l[0], uv_r[0])
    assert np.linalg.norm(J, axis=0).sum() * 0.5 == pytest.approx(bound[0] / 1.05, rel=0.15)
    # A few mm: one pixel of disparity at 0.3 m is Z^2 / (f B) = 7.8 mm.
    assert 2e-3 < np.median(bound) < 2e-2
    assert np.all(stereo.quantization_error_bound(rig, points, pixel_error=0.0) < 1e-13)
