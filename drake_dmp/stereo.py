"""Stereo camera geometry (pure numpy): the one source of truth of the camera chain.

Pinhole cameras, the HOAP-3 head's stereo pair, projection, triangulation, calibration errors
and the triangulation error they predict. The Drake systems of :mod:`drake_dmp.systems.camera`
call these functions and never repeat the math; the tests compare the rendered chain with them.

Frames and conventions (monogram notation):

* ``C``: the reference frame the rig is calibrated in. For the HOAP-3 head it is the CHEST
  frame (x forward, y left, z up; :data:`drake_dmp.robots.HOAP3_CHEST_FRAME`).
* ``K``: a camera frame, Drake's convention: origin at the optical centre, +z along the optical
  axis, +x to the right of the image, +y down the image. ``X_CK`` is a (4, 4) homogeneous
  matrix (the pose of K in C).
* Pixels: ``(u, v)`` = (column, row), continuous, Drake's convention (that of its VTK
  renderer): the pixel with integer indices (column i, row j) covers [i, i + 1) x [j, j + 1), so
  its centre is at (i + 0.5, j + 0.5) and a blob's centroid is the mean of its pixel indices plus
  0.5. Drake's ``CameraInfo(width, height, fov_y)`` puts the principal point at
  ``(width / 2 - 0.5, height / 2 - 0.5)``, the centre of pixel (width / 2 - 1, height / 2 - 1).

Projection: ``u = fx x / z + cx``, ``v = fy y / z + cy`` with ``p_KO = (x, y, z)``, z > 0.

Triangulation is the **midpoint method**: each pixel gives a ray from its camera's optical centre;
the estimate is the midpoint of the shortest segment between the two rays (a 2 x 2 linear least
squares problem in the two ray lengths), and the segment's length is returned as ``ray_gap`` (0
for a consistent pair; large for a wrong pair, e.g. two different blobs).

A *calibration* is the camera model the robot believes: :func:`draw_believed_rig` perturbs the
true rig's mounts (a small rotation and translation of each camera, in the camera frame) and
intrinsics (relative focal-length errors, principal-point errors in pixels), drawn once from
``numpy.random.default_rng(seed)``. :func:`predicted_estimate` is what a perfect detector plus a
believed calibration yields for an object at p_CO; its difference from p_CO is the systematic
error of the chain, which depends on where the object is (:func:`systematic_errors`).

A sphere's image is not centred on the projection of its centre (perspective: the image is an
ellipse stretched away from the principal point); :func:`sphere_image_center` gives the centre
of that ellipse (the centroid of the blob a perfect segmentation finds), and the predicted
estimates use it when a radius is given.
"""

import dataclasses
import math

import numpy as np

__all__ = [
    "CameraIntrinsics",
    "PinholeCamera",
    "StereoRig",
    "Triangulation",
    "CalibrationErrorConfig",
    "HOAP3_HEAD",
    "Hoap3HeadGeometry",
    "BehindCameraError",
    "ParallelRaysError",
    "R_CK_FORWARD",
    "pose",
    "rotation_from_rotvec",
    "hoap3_eye_poses",
    "hoap3_stereo_rig",
    "draw_believed_rig",
    "quantize_pixels",
    "sphere_image_center",
    "sphere_image_area",
    "predicted_estimate",
    "systematic_errors",
    "triangulation_jacobian",
    "quantization_error_bound",
]


class BehindCameraError(ValueError):
    """A point at or behind a camera's optical centre (depth <= 0), or a triangulated point
    behind a camera (negative ray length)."""


class ParallelRaysError(ValueError):
    """The two rays of a triangulation are (nearly) parallel: no depth can be recovered."""


def _finite(value, name: str, shape_tail: tuple) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape[a.ndim - len(shape_tail):] != shape_tail or a.ndim < len(shape_tail):
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, shape_tail))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{name} has a non-finite entry at index {tuple(int(i) for i in bad)}: "
                         f"{a[tuple(bad)]}")
    return a


def pose(R, p) -> np.ndarray:
    """The (4, 4) homogeneous matrix of rotation ``R`` (3, 3) and translation ``p`` (3)."""
    X = np.eye(4)
    X[:3, :3] = np.asarray(R, dtype=float)
    X[:3, 3] = np.asarray(p, dtype=float)
    return X


def _inverse(X: np.ndarray) -> np.ndarray:
    R, p = X[:3, :3], X[:3, 3]
    return pose(R.T, -R.T @ p)


def rotation_from_rotvec(w) -> np.ndarray:
    """The rotation matrix exp([w]x) of the rotation vector ``w`` (3, rad; Rodrigues)."""
    w = _finite(w, "w", (3,))
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3)
    k = w / theta
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * Kx + (1.0 - math.cos(theta)) * Kx @ Kx


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


#: The orientation of a camera frame K looking along +x of a frame with z up (x forward, y left):
#: the camera's +z (optical axis) is +x, its +x (image right) is -y, its +y (image down) is -z.
R_CK_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
R_CK_FORWARD.setflags(write=False)


@dataclasses.dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics: image size (pixels), focal lengths and principal point (pixels)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"CameraIntrinsics.{name} must be an integer >= 1, got {value!r}")
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)):
                raise ValueError(f"CameraIntrinsics.{name} must be a finite number, got {value!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"CameraIntrinsics: fx and fy must be > 0, got {self.fx!r}, {self.fy!r}")

    @classmethod
    def from_fov_y(cls, *, width: int, height: int, fov_y: float) -> "CameraIntrinsics":
        """Square pixels with the vertical field of view ``fov_y`` (rad) and the principal point
        at the image centre, as Drake's ``CameraInfo(width, height, fov_y)``."""
        if not (math.isfinite(fov_y) and 0 < fov_y < math.pi):
            raise ValueError(f"CameraIntrinsics.from_fov_y: fov_y must be in (0, pi) rad, got {fov_y!r}")
        f = height / 2.0 / math.tan(fov_y / 2.0)
        return cls(width=int(width), height=int(height), fx=f, fy=f, cx=width / 2.0 - 0.5, cy=height / 2.0 - 0.5)

    @property
    def fov_x(self) -> float:
        """Horizontal field of view (rad) of a centred principal point."""
        return 2.0 * math.atan(self.width / 2.0 / self.fx)

    @property
    def fov_y(self) -> float:
        return 2.0 * math.atan(self.height / 2.0 / self.fy)

    def matrix(self) -> np.ndarray:
        """The (3, 3) camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def contains(self, uv, *, margin: float = 0.0) -> np.ndarray:
        """True where the pixel positions ``uv`` (..., 2) lie at least ``margin`` pixels inside
        the image (which spans [0, width] x [0, height])."""
        uv = np.asarray(uv, dtype=float)
        return ((uv[..., 0] >= margin) & (uv[..., 0] <= self.width - margin)
                & (uv[..., 1] >= margin) & (uv[..., 1] <= self.height - margin))


@dataclasses.dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera: intrinsics and the pose ``X_CK`` (4, 4) of its frame K in C."""

    intrinsics: CameraIntrinsics
    X_CK: np.ndarray

    def __post_init__(self):
        X = _finite(self.X_CK, "PinholeCamera.X_CK", (4, 4))
        if X.shape != (4, 4):
            raise ValueError(f"PinholeCamera.X_CK must be (4, 4), got {X.shape}")
        R = X[:3, :3]
        if not (np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0
                and np.allclose(X[3], [0, 0, 0, 1])):
            raise ValueError("PinholeCamera.X_CK must be a rigid transform (orthonormal rotation, det +1, "
                             "last row 0 0 0 1)")
        X = X.copy()
        X.setflags(write=False)
        object.__setattr__(self, "X_CK", X)

    @property
    def p_CK(self) -> np.ndarray:
        """The optical centre in C."""
        return self.X_CK[:3, 3]

    def in_camera(self, p_CO) -> np.ndarray:
        """p_KO (..., 3) of points p_CO (..., 3)."""
        p = _finite(p_CO, "p_CO", (3,))
        R, t = self.X_CK[:3, :3], self.X_CK[:3, 3]
        return (p - t) @ R

    def project(self, p_CO, *, min_depth: float = 1e-6) -> np.ndarray:
        """The pixel positions (u, v) (..., 2) of points p_CO (..., 3).

        Raises:
            ValueError: non-finite or badly shaped p_CO.
            BehindCameraError: a point with depth (camera z) <= ``min_depth``.
        """
        p_K = self.in_camera(p_CO)
        z = p_K[..., 2]
        if np.any(z <= min_depth):
            bad = np.argwhere(np.atleast_1d(z <= min_depth))[0]
            raise BehindCameraError(f"PinholeCamera.project: point {tuple(int(i) for i in bad)} of p_CO is at depth "
                                    f"{np.atleast_1d(z)[tuple(bad)]:.6g} m, not in front of the camera")
        k = self.intrinsics
        return np.stack([k.fx * p_K[..., 0] / z + k.cx, k.fy * p_K[..., 1] / z + k.cy], axis=-1)

    def ray(self, uv) -> np.ndarray:
        """Unit directions in C (..., 3) of the rays through pixel positions ``uv`` (..., 2)."""
        uv = _finite(uv, "uv", (2,))
        k = self.intrinsics
        d_K = np.stack([(uv[..., 0] - k.cx) / k.fx, (uv[..., 1] - k.cy) / k.fy, np.ones(uv.shape[:-1])], axis=-1)
        d_C = d_K @ self.X_CK[:3, :3].T
        return d_C / np.linalg.norm(d_C, axis=-1, keepdims=True)


@dataclasses.dataclass(frozen=True)
class Triangulation:
    """The result of :meth:`StereoRig.triangulate`: the estimate p_CO (..., 3), the distance
    between the two rays at their closest points ``ray_gap`` (...), and the ray lengths
    ``depth_left`` / ``depth_right`` (...) from each optical centre to its closest point (m)."""

    p_CO: np.ndarray
    ray_gap: np.ndarray
    depth_left: np.ndarray
    depth_right: np.ndarray


@dataclasses.dataclass(frozen=True)
class StereoRig:
    """Two pinhole cameras calibrated in the same frame C."""

    left: PinholeCamera
    right: PinholeCamera

    @property
    def baseline(self) -> float:
        """Distance between the optical centres (m)."""
        return float(np.linalg.norm(self.left.p_CK - self.right.p_CK))

    def project(self, p_CO) -> tuple[np.ndarray, np.ndarray]:
        """(uv_left, uv_right), each (..., 2), of points p_CO (..., 3)."""
        return self.left.project(p_CO), self.right.project(p_CO)

    def triangulate(self, uv_left, uv_right, *, parallel_tolerance: float = 1e-9) -> Triangulation:
        """The midpoint triangulation of pixel positions ``uv_left`` and ``uv_right`` (..., 2).

        Rays o_l + s d_l and o_r + t d_r (unit d); (s, t) minimizes |o_l + s d_l - o_r - t d_r|^2:
        [1, -b; -b, 1] [s; t] = [-d_l.w; d_r.w] with b = d_l.d_r, w = o_l - o_r, whose
        determinant 1 - b^2 = |d_l x d_r|^2 vanishes for parallel rays.

        Raises:
            ValueError: non-finite or badly shaped pixels (naming the argument and entry).
            ParallelRaysError: |d_l x d_r|^2 <= ``parallel_tolerance``.
            BehindCameraError: the closest point lies behind a camera (s <= 0 or t <= 0).
        """
        uv_left = _finite(uv_left, "uv_left", (2,))
        uv_right = _finite(uv_right, "uv_right", (2,))
        if uv_left.shape != uv_right.shape:
            raise ValueError(f"uv_left and uv_right must have the same shape, got {uv_left.shape} and "
                             f"{uv_right.shape}")
        d_l, d_r = self.left.ray(uv_left), self.right.ray(uv_right)
        o_l, o_r = self.left.p_CK, self.right.p_CK
        w = o_l - o_r
        b = np.sum(d_l * d_r, axis=-1)
        det = 1.0 - b * b
        if np.any(det <= parallel_tolerance):
            raise ParallelRaysError(f"StereoRig.triangulate: the rays are parallel (1 - cos^2 = "
                                    f"{np.min(det):.3g} <= {parallel_tolerance:g}); no depth")
        e_l, e_r = np.sum(d_l * w, axis=-1), np.sum(d_r * w, axis=-1)
        s = (b * e_r - e_l) / det
        t = (e_r - b * e_l) / det
        if np.any(s <= 0) or np.any(t <= 0):
            raise BehindCameraError(f"StereoRig.triangulate: the rays meet behind a camera (ray lengths "
                                    f"{np.min(s):.4g} m, {np.min(t):.4g} m)")
        a = o_l + s[..., None] * d_l
        c = o_r + t[..., None] * d_r
        return Triangulation(p_CO=0.5 * (a + c), ray_gap=np.linalg.norm(a - c, axis=-1), depth_left=s, depth_right=t)


# ---------------------------------------------------------------------------------------------
# The HOAP-3 head.


@dataclasses.dataclass(frozen=True)
class Hoap3HeadGeometry:
    """The stereo head of ``models/hoap3/hoap3.urdf`` (lengths in m, in the CHEST frame C).

    The head body ``head`` is fixed on the chest at ``p_C_head``. Each eye is a sphere of
    ``eye_radius`` centred at ``p_C_eye_left`` / mirrored for the right eye (baseline
    ``2 * p_C_eye_left[1]``); its camera sits on the front of the eye, looking along the gaze:
    with the gaze rotation R_g = Rz(pan) Ry(tilt) (pan > 0 turns left, tilt > 0 looks down),
    ``R_CK = R_g R_CK_FORWARD`` and ``p_CK = p_C_eye + R_g [eye_radius, 0, 0]``. At zero gaze the
    cameras are the URDF's ``head_camera_left`` / ``head_camera_right`` frames.

    Numbers: the baseline, 6 cm, is the interocular distance of a head about 11 cm wide on a
    60 cm robot (a human's is 6.3 cm; the HOAP-3 head cameras are a few centimetres apart); the
    published HOAP-3 camera sheet is not in this repository, so this and the field of view
    (:data:`HOAP3_HEAD` ``fov_y_deg``, 64 deg vertical, 80 deg horizontal at 4:3, a common
    wide lens of small-robot CCD cameras) are modelling choices, chosen so that the whole
    right-arm workspace is in both images at the default gaze. Images are rendered at
    320 x 240 (the HOAP-3's cameras deliver 640 x 480 class images; half size halves the
    render cost, see ``bench/bench_camera.py``).
    """

    p_C_head: tuple = (-0.03, 0.0, 0.11)
    p_C_eye_left: tuple = (0.015, 0.03, 0.12)
    eye_radius: float = 0.012
    width: int = 320
    height: int = 240
    fov_y_deg: float = 64.0

    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_fov_y(width=self.width, height=self.height, fov_y=math.radians(self.fov_y_deg))


HOAP3_HEAD = Hoap3HeadGeometry()
"""The geometry of the HOAP-3 head in ``models/hoap3/hoap3.urdf`` (tested against the model)."""


def hoap3_eye_poses(*, pan_deg: float = 0.0, tilt_deg: float = 0.0,
                    head: Hoap3HeadGeometry = HOAP3_HEAD) -> tuple[np.ndarray, np.ndarray]:
    """(X_CK_left, X_CK_right), the (4, 4) poses of the two cameras in the CHEST frame for the
    gaze (``pan_deg`` > 0 left, ``tilt_deg`` > 0 down; see :class:`Hoap3HeadGeometry`)."""
    for name, value in (("pan_deg", pan_deg), ("tilt_deg", tilt_deg)):
        if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)
                and abs(value) < 90):
            raise ValueError(f"hoap3_eye_poses: {name} must be a finite angle in (-90, 90) deg, got {value!r}")
    R_g = _rot_z(math.radians(pan_deg)) @ _rot_y(math.radians(tilt_deg))
    R_CK = R_g @ R_CK_FORWARD
    eye = np.asarray(head.p_C_eye_left, dtype=float)
    poses = []
    for sign in (1.0, -1.0):
        centre = eye * np.array([1.0, sign, 1.0])
        poses.append(pose(R_CK, centre + R_g @ np.array([head.eye_radius, 0.0, 0.0])))
    return poses[0], poses[1]


def hoap3_stereo_rig(*, pan_deg: float = 0.0, tilt_deg: float = 0.0, intrinsics: CameraIntrinsics | None = None,
                     head: Hoap3HeadGeometry = HOAP3_HEAD) -> StereoRig:
    """The TRUE stereo rig of the HOAP-3 head at a gaze (both cameras with ``intrinsics``,
    default the head's)."""
    intrinsics = head.intrinsics() if intrinsics is None else intrinsics
    X_l, X_r = hoap3_eye_poses(pan_deg=pan_deg, tilt_deg=tilt_deg, head=head)
    return StereoRig(left=PinholeCamera(intrinsics, X_l), right=PinholeCamera(intrinsics, X_r))


# ---------------------------------------------------------------------------------------------
# Calibration errors.


@dataclasses.dataclass
class CalibrationErrorConfig:
    """Standard deviations of the calibration error of each camera, drawn once per calibration
    by :func:`draw_believed_rig` (independent per camera and per axis, Gaussian).

    Defaults are those of a careful but not perfect calibration: 0.3 deg of mount rotation,
    1 mm of mount translation, 1 % of focal length and 1.5 pixels of principal point (at 320 x
    240). Zero everywhere: the believed rig is the true one."""

    rotation_std_deg: float = 0.3
    """Rotation of each camera mount about each of its axes (deg)."""
    translation_std: float = 0.001
    """Translation of each camera mount along each of its axes (m)."""
    focal_relative_std: float = 0.01
    """Relative error of fx and fy (fx_believed = fx (1 + e)), independent for fx and fy."""
    principal_point_std: float = 1.5
    """Error of cx and cy (pixels)."""

    def validate(self) -> None:
        for name in ("rotation_std_deg", "translation_std", "focal_relative_std", "principal_point_std"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"CalibrationErrorConfig.{name} must be a finite number >= 0, got {value!r}")
        if self.focal_relative_std >= 0.2:
            raise ValueError(f"CalibrationErrorConfig.focal_relative_std must be < 0.2, got {self.focal_relative_std!r}")


def draw_believed_rig(true_rig: StereoRig, errors: CalibrationErrorConfig, *, seed: int) -> StereoRig:
    """The rig a calibration believes: each camera of ``true_rig`` with a mount error
    X_CK_believed = X_CK_true [R(w), dp] (w ~ N(0, rotation_std^2 I) rad, dp ~ N(0,
    translation_std^2 I) in the camera frame) and intrinsics fx (1 + e_x), fy (1 + e_y),
    cx + d_x, cy + d_y. Drawn from ``numpy.random.default_rng(seed)`` in the order left, right;
    each camera draws w (3), dp (3), (e_x, e_y), (d_x, d_y). The same seed gives the same
    calibration."""
    if not isinstance(errors, CalibrationErrorConfig):
        raise ValueError(f"draw_believed_rig: errors must be a CalibrationErrorConfig, got {type(errors).__name__}")
    errors.validate()
    if isinstance(seed, bool) or int(seed) != seed:
        raise ValueError(f"draw_believed_rig: seed must be an integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    cameras = []
    for camera in (true_rig.left, true_rig.right):
        w = rng.normal(size=3) * math.radians(errors.rotation_std_deg)
        dp = rng.normal(size=3) * errors.translation_std
        e = rng.normal(size=2) * errors.focal_relative_std
        d = rng.normal(size=2) * errors.principal_point_std
        k = camera.intrinsics
        intrinsics = CameraIntrinsics(width=k.width, height=k.height, fx=k.fx * (1.0 + e[0]), fy=k.fy * (1.0 + e[1]),
                                      cx=k.cx + d[0], cy=k.cy + d[1])
        cameras.append(PinholeCamera(intrinsics, camera.X_CK @ pose(rotation_from_rotvec(w), dp)))
    return StereoRig(left=cameras[0], right=cameras[1])


def quantize_pixels(uv) -> np.ndarray:
    """Pixel positions moved to the centre of the pixel that contains them, floor(uv) + 0.5 (an
    integer-pixel detector; each coordinate moves by at most half a pixel)."""
    return np.floor(_finite(uv, "uv", (2,))) + 0.5


def sphere_image_center(camera: PinholeCamera, p_CO, radius: float) -> np.ndarray:
    """The centre (u, v) (..., 2) of the image of a sphere of ``radius`` centred at p_CO.

    In normalized image coordinates the image of a sphere is an ellipse symmetric about the line
    from the principal point through the centre's projection; its major-axis ends are the images
    of the two rays tangent to the sphere in the plane of that line and the optical axis, at
    angles theta +- alpha from the axis (theta of the centre, sin alpha = radius / distance).
    So its centre lies at (tan(theta + alpha) + tan(theta - alpha)) / 2 along that line; the
    intrinsics (an affine map) carry ellipse centres to ellipse centres. ``radius`` 0: the
    projection of p_CO.

    Raises:
        BehindCameraError: the sphere is not entirely in front of the camera (theta + alpha >= 90 deg
            or the optical centre inside the sphere).
    """
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"sphere_image_center: radius must be finite and >= 0, got {radius!r}")
    p_K = camera.in_camera(p_CO)
    distance = np.linalg.norm(p_K, axis=-1)
    if np.any(distance <= radius):
        raise BehindCameraError("sphere_image_center: the optical centre is inside the sphere")
    lateral = np.linalg.norm(p_K[..., :2], axis=-1)
    theta = np.arctan2(lateral, p_K[..., 2])
    alpha = np.arcsin(radius / distance)
    if np.any(theta + alpha >= math.pi / 2 - 1e-9):
        raise BehindCameraError("sphere_image_center: the sphere reaches behind the camera's image plane "
                                "(theta + alpha >= 90 deg)")
    r = 0.5 * (np.tan(theta + alpha) + np.tan(theta - alpha))
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(lateral[..., None] > 0, p_K[..., :2] / lateral[..., None], 0.0)
    x = r[..., None] * direction
    k = camera.intrinsics
    return np.stack([k.fx * x[..., 0] + k.cx, k.fy * x[..., 1] + k.cy], axis=-1)


def sphere_image_area(camera: PinholeCamera, p_CO, radius: float) -> np.ndarray:
    """The area (pixels^2) (...) of the image of a sphere of ``radius`` centred at p_CO: the
    ellipse of :func:`sphere_image_center`, pi a b fx fy in normalized coordinates with
    a = (tan(theta + alpha) - tan(theta - alpha)) / 2 and b from the cone
    (x . c)^2 = cos^2(alpha) |x|^2 at the ellipse centre r_c: b^2 = (r_c sin(theta) + cos(theta))^2 /
    cos^2(alpha) - r_c^2 - 1. On the axis it is pi (f tan(alpha))^2."""
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"sphere_image_area: radius must be finite and > 0, got {radius!r}")
    p_K = camera.in_camera(p_CO)
    distance = np.linalg.norm(p_K, axis=-1)
    if np.any(distance <= radius):
        raise BehindCameraError("sphere_image_area: the optical centre is inside the sphere")
    theta = np.arctan2(np.linalg.norm(p_K[..., :2], axis=-1), p_K[..., 2])
    alpha = np.arcsin(radius / distance)
    if np.any(theta + alpha >= math.pi / 2 - 1e-9):
        raise BehindCameraError("sphere_image_area: the sphere reaches behind the camera's image plane")
    a = 0.5 * (np.tan(theta + alpha) - np.tan(theta - alpha))
    r_c = 0.5 * (np.tan(theta + alpha) + np.tan(theta - alpha))
    b = np.sqrt(np.maximum((r_c * np.sin(theta) + np.cos(theta)) ** 2 / np.cos(alpha) ** 2 - r_c ** 2 - 1.0, 0.0))
    k = camera.intrinsics
    return math.pi * a * b * k.fx * k.fy


def predicted_estimate(true_rig: StereoRig, believed_rig: StereoRig, p_CO, *, radius: float = 0.0,
                       quantize: bool = False) -> Triangulation:
    """What the chain estimates for an object at p_CO (..., 3): the true cameras see the centre
    of the sphere's image (:func:`sphere_image_center`; ``radius`` 0: the projection of p_CO),
    optionally rounded to pixels, and the believed rig triangulates it. ``p_CO - result.p_CO``
    is minus the error; with ``believed_rig = true_rig``, ``radius = 0`` and no quantization it
    is p_CO itself (to rounding)."""
    uv_l = sphere_image_center(true_rig.left, p_CO, radius)
    uv_r = sphere_image_center(true_rig.right, p_CO, radius)
    if quantize:
        uv_l, uv_r = quantize_pixels(uv_l), quantize_pixels(uv_r)
    return believed_rig.triangulate(uv_l, uv_r)


def systematic_errors(true_rig: StereoRig, believed_rig: StereoRig, p_CO, *, radius: float = 0.0) -> np.ndarray:
    """The error vectors (..., 3) estimate - p_CO of a perfect detector (no quantization, no
    noise) with the believed calibration, at points p_CO (..., 3)."""
    p = _finite(p_CO, "p_CO", (3,))
    return predicted_estimate(true_rig, believed_rig, p, radius=radius).p_CO - p


def triangulation_jacobian(rig: StereoRig, uv_left, uv_right, *, step: float = 1e-3) -> np.ndarray:
    """d p_CO / d (u_l, v_l, u_r, v_r), shape (3, 4), of :meth:`StereoRig.triangulate` at one pixel
    pair (central differences of ``step`` pixels; the map is smooth and nearly linear at the
    pixel scale)."""
    uv = np.concatenate([_finite(uv_left, "uv_left", (2,)).reshape(2), _finite(uv_right, "uv_right", (2,)).reshape(2)])
    J = np.empty((3, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = step
        plus = rig.triangulate((uv + e)[:2], (uv + e)[2:]).p_CO
        minus = rig.triangulate((uv - e)[:2], (uv - e)[2:]).p_CO
        J[:, j] = (plus - minus) / (2.0 * step)
    return J


def quantization_error_bound(rig: StereoRig, p_CO, *, pixel_error: float = 0.5) -> np.ndarray:
    """An upper bound (m) of |triangulate(uv + e) - p_CO| over pixel errors e with |e_j| <=
    ``pixel_error`` on each of the four coordinates (u_l, v_l, u_r, v_r), at points p_CO (n, 3) or
    (3,): 1.05 times the largest exact error at the 16 corners of that error cube.

    For an affine map the largest error over a cube is at a corner; the triangulation is affine
    to within a few per cent at the pixel scale (depth is f B / disparity: the curvature is about
    2 e / disparity, 3 % for e = 0.5 px at 35 px of disparity), and the 5 % margin covers it
    (tests/test_stereo.py checks random errors inside the cube against it). Rounding to pixels
    (:func:`quantize_pixels`) has ``pixel_error`` 0.5."""
    if not (math.isfinite(pixel_error) and pixel_error >= 0):
        raise ValueError(f"quantization_error_bound: pixel_error must be finite and >= 0, got {pixel_error!r}")
    p = _finite(p_CO, "p_CO", (3,))
    points = p.reshape(-1, 3)
    uv_l, uv_r = rig.project(points)
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4, indexing="ij")).reshape(4, -1).T * pixel_error  # (16, 4)
    moved = rig.triangulate(uv_l[:, None, :] + signs[None, :, :2], uv_r[:, None, :] + signs[None, :, 2:]).p_CO
    bound = 1.05 * np.max(np.linalg.norm(moved - points[:, None, :], axis=-1), axis=1)
    return bound.reshape(p.shape[:-1])
