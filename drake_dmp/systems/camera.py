"""The camera chain's LeafSystems: colour-blob detection, stereo triangulation, and coloured scene
objects placed by a port (the geometry is in :mod:`drake_dmp.stereo`; wiring in
:func:`drake_dmp.systems.builders.add_stereo_head`).

* :class:`BlobDetector` -- one colour image (``ImageRgba8U``) -> ``detection`` =
  [u, v, valid, n_pixels, n_blobs]: colour segmentation by an RGB box, connected components
  (``scipy.ndimage.label``), the centroid of the largest component. A second component of the
  same colour is counted (``n_blobs``) and, by default, makes the frame invalid (never averaged
  into one centroid).
* :class:`StereoTriangulator` -- two detections -> p_CO_estimated in the rig's frame C (the
  CHEST frame of the HOAP-3 head) with the BELIEVED calibration (a :class:`~drake_dmp.stereo.StereoRig`),
  at the camera period; holds the last valid estimate.
* :class:`PositionedGeometry` -- a SceneGraph source with one coloured shape (the object, an
  occluder, a distractor) whose position comes from an optional input port or from a context
  parameter (:meth:`PositionedGeometry.set_position`): placing it on a 1 cm grid costs a
  parameter write, moving it at 30 Hz is a connected source.

Image noise: per-channel Gaussian noise of ``BlobDetectorConfig.noise_std`` (intensity units)
added before segmentation (rounded to integer levels). Each detector draws one noise field of
(height + 64) x (width + 64) x 3 normals at construction from ``numpy.random.default_rng((noise_seed, camera_id))``;
frame ``key`` (the ``noise_key`` input, wired to the triangulator's ``frame_index`` state
output) uses the crop of it at an offset in [0, 64)^2 drawn from ``default_rng((noise_seed,
camera_id, key))``. A pure function of the context (the same frame always gets the same noise),
4096 different fields, and a crop costs a slice instead of 230,400 normal draws per image
(more than detection itself).
"""

import atexit
import collections
import copy
import dataclasses
import hashlib
import math
import os
import pickle
import subprocess
import sys

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (FramePoseVector, GeometryFrame, GeometryInstance, IllustrationProperties,
                              PerceptionProperties, RenderLabel, Rgba)
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex
from pydrake.systems.sensors import ImageRgba8U
from scipy import ndimage

from drake_dmp import stereo
from drake_dmp.systems._ports import PortAccessors, eval_finite

__all__ = [
    "DETECTION_SIZE",
    "BlobDetectorConfig",
    "BlobDetection",
    "detect_blob",
    "BlobDetector",
    "StereoTriangulatorConfig",
    "StereoTriangulator",
    "TRIANGULATION_STATUS",
    "PositionedGeometry",
    "NO_DETECTION",
    "RenderWorker",
    "shared_render_worker",
    "StereoCapture",
]

#: Entries of a ``detection`` vector: u, v (pixels), valid (0/1), n_pixels, n_blobs.
DETECTION_SIZE = 5
MULTIPLE_BLOB_POLICIES = ("reject", "largest")


@dataclasses.dataclass
class BlobDetectorConfig:
    """Colour segmentation and validity rules of a :class:`BlobDetector` (RGB 0-255).

    A pixel has the object's colour when its ``channel`` (0 red, 1 green, 2 blue) is at least
    ``min_value`` and at least ``min_ratio`` times each other channel: a test of the hue, not the
    brightness, so the darker shaded rim of the sphere still belongs to it. The defaults segment
    the saturated red of :data:`~drake_dmp.systems.builders.OBJECT_RGBA` and nothing of the
    HOAP-3 model (blue, grey, white, black) or Drake's light-blue background."""

    channel: int = 0
    min_value: int = 30
    min_ratio: float = 2.0
    min_pixels: int = 20
    """A component of at least this many pixels is a blob; a frame is valid only with a blob."""
    multiple_blobs: str = "reject"
    """With two or more blobs: "reject" (the frame is invalid: which one is the object is
    ambiguous) or "largest" (the largest blob is taken). ``n_blobs`` reports the count either way."""
    reject_border: bool = True
    """A blob touching the image border is cut off (its centroid is biased): invalid frame."""
    connectivity: int = 8
    """4 or 8: the pixel neighbourhood of connected components."""
    noise_std: float = 0.0
    """Per-channel Gaussian image noise before segmentation (intensity units; 0: none)."""
    noise_seed: int = 0
    quantize: bool = False
    """Round the centroid to the nearest pixel (an integer-pixel detector)."""

    def validate(self) -> None:
        if self.channel not in (0, 1, 2):
            raise ValueError(f"BlobDetectorConfig.channel must be 0, 1 or 2 (R, G, B), got {self.channel!r}")
        if not (isinstance(self.min_value, (int, float)) and 0 <= self.min_value <= 255):
            raise ValueError(f"BlobDetectorConfig.min_value must be in [0, 255], got {self.min_value!r}")
        if not (isinstance(self.min_ratio, (int, float)) and math.isfinite(self.min_ratio) and self.min_ratio > 1):
            raise ValueError(f"BlobDetectorConfig.min_ratio must be a finite number > 1, got {self.min_ratio!r}")
        if isinstance(self.min_pixels, bool) or int(self.min_pixels) != self.min_pixels or self.min_pixels < 1:
            raise ValueError(f"BlobDetectorConfig.min_pixels must be an integer >= 1, got {self.min_pixels!r}")
        if self.multiple_blobs not in MULTIPLE_BLOB_POLICIES:
            raise ValueError(f"BlobDetectorConfig.multiple_blobs must be one of {MULTIPLE_BLOB_POLICIES}, got "
                             f"{self.multiple_blobs!r}")
        if self.connectivity not in (4, 8):
            raise ValueError(f"BlobDetectorConfig.connectivity must be 4 or 8, got {self.connectivity!r}")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0):
            raise ValueError(f"BlobDetectorConfig.noise_std must be finite and >= 0, got {self.noise_std!r}")


@dataclasses.dataclass(frozen=True)
class BlobDetection:
    """The result of :func:`detect_blob`: the chosen blob's centroid (u, v) (-1, -1 when there is
    no blob: outputs stay finite), ``valid``, its pixel count ``n_pixels`` (0 without a blob), the number of blobs
    ``n_blobs`` and why a frame is invalid (``reason``: "", "no_blob", "multiple_blobs",
    "border")."""

    u: float
    v: float
    valid: bool
    n_pixels: int
    n_blobs: int
    reason: str

    def to_vector(self) -> np.ndarray:
        return np.array([self.u, self.v, float(self.valid), float(self.n_pixels), float(self.n_blobs)])


_STRUCTURE = {4: np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]]), 8: np.ones((3, 3), dtype=int)}


def detect_blob(rgb: np.ndarray, config: BlobDetectorConfig) -> BlobDetection:
    """Segments ``rgb`` (height, width, >= 3; uint8 or float 0-255) and returns the detection
    (pure numpy/scipy; :class:`BlobDetector` calls it). The centroid is the mean of the pixel
    indices (column, row) of the largest connected component plus 0.5: the pixel with indices
    (i, j) is centred at (u, v) = (i + 0.5, j + 0.5), the convention of :mod:`drake_dmp.stereo`."""
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise ValueError(f"detect_blob: the image must be (height, width, >= 3 channels), got {rgb.shape}")
    c = config.channel
    main = rgb[..., c].astype(np.float32)
    others = np.maximum(rgb[..., (c + 1) % 3], rgb[..., (c + 2) % 3]).astype(np.float32)
    mask = (main >= config.min_value) & (main >= config.min_ratio * others)
    if not mask.any():
        return BlobDetection(-1.0, -1.0, False, 0, 0, "no_blob")
    labels, n = ndimage.label(mask, structure=_STRUCTURE[config.connectivity])
    sizes = np.bincount(labels.ravel())[1:]  # component k + 1 has sizes[k] pixels
    blobs = np.flatnonzero(sizes >= config.min_pixels)
    if blobs.size == 0:
        return BlobDetection(-1.0, -1.0, False, 0, 0, "no_blob")
    largest = int(blobs[np.argmax(sizes[blobs])]) + 1
    rows, cols = np.nonzero(labels == largest)
    u, v = float(cols.mean()) + 0.5, float(rows.mean()) + 0.5  # pixel (i, j) is centred at (i + .5, j + .5)
    if config.quantize:
        u, v = math.floor(u) + 0.5, math.floor(v) + 0.5
    n_blobs, n_pixels = int(blobs.size), int(sizes[largest - 1])
    height, width = mask.shape
    if n_blobs > 1 and config.multiple_blobs == "reject":
        return BlobDetection(u, v, False, n_pixels, n_blobs, "multiple_blobs")
    if config.reject_border and (rows.min() == 0 or cols.min() == 0 or rows.max() == height - 1
                                 or cols.max() == width - 1):
        return BlobDetection(u, v, False, n_pixels, n_blobs, "border")
    return BlobDetection(u, v, True, n_pixels, n_blobs, "")


class BlobDetector(PortAccessors, LeafSystem):
    """Finds a coloured blob in a colour image (:func:`detect_blob`).

    .. pydrake_system::

        name: BlobDetector
        input_ports:
        - color_image
        - noise_key
        output_ports:
        - detection

    ``color_image``: an ``ImageRgba8U`` (connect an ``RgbdSensor``'s color image). ``noise_key``
    (1): read only when ``config.noise_std > 0``; any finite number, the frame's key of the image
    noise (see the module docstring; :func:`~drake_dmp.systems.builders.add_stereo_head` wires the
    triangulator's ``frame_index``). ``detection`` (5): [u, v, valid, n_pixels, n_blobs], u = v =
    -1 when no blob was found (valid 0); a non-finite ``noise_key`` is a NonFiniteInputError.
    No state: the detection is computed from the image when evaluated (a reader at the camera
    rate renders and detects once per frame; do not log this port at the plant's rate, log the
    triangulator's). ``image_size`` (width, height) is needed with image noise (its noise field).
    """

    _NOISE_MARGIN = 64

    def __init__(self, config: BlobDetectorConfig | None = None, *, camera_id: int = 0, image_size=None):
        super().__init__()
        config = BlobDetectorConfig() if config is None else config
        if not isinstance(config, BlobDetectorConfig):
            raise ValueError(f"BlobDetector: config must be a BlobDetectorConfig, got {type(config).__name__}")
        config.validate()
        self._config = copy.deepcopy(config)
        self._camera_id = int(camera_id)
        self._noise_field = None
        if config.noise_std > 0:
            if image_size is None:
                raise ValueError("BlobDetector: image noise (noise_std > 0) needs image_size=(width, height)")
            width, height = (int(n) for n in image_size)
            rng = np.random.default_rng((int(config.noise_seed), self._camera_id))
            field = rng.standard_normal((height + self._NOISE_MARGIN, width + self._NOISE_MARGIN, 3), dtype=np.float32)
            field = np.rint(field * np.float32(config.noise_std)).astype(np.int16)  # a camera's integer levels
            field.setflags(write=False)
            self._noise_field = field  # a parameter fixed at construction, like the config
        self._image_port = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U()))
        self._key_port = self.DeclareVectorInputPort("noise_key", 1)
        prerequisites = {self._image_port.ticket()}
        if config.noise_std > 0:
            prerequisites.add(self._key_port.ticket())
        self.DeclareVectorOutputPort("detection", DETECTION_SIZE, self._calc_detection,
                                     prerequisites_of_calc=prerequisites)

    @property
    def config(self) -> BlobDetectorConfig:
        return copy.deepcopy(self._config)

    def noisy_rgb(self, rgb: np.ndarray, key: float) -> np.ndarray:
        """``rgb`` with this detector's image noise for frame ``key`` (int16 levels clipped to 0-255)."""
        if not math.isfinite(key):
            raise ValueError(f"BlobDetector.noisy_rgb: key must be finite, got {key!r}")
        if self._noise_field is None:
            return rgb.astype(np.int16)
        height, width = rgb.shape[:2]
        field = self._noise_field
        if field.shape[0] < height + self._NOISE_MARGIN or field.shape[1] < width + self._NOISE_MARGIN:
            raise ValueError(f"BlobDetector: the image is {width} x {height}, larger than the image_size the "
                             f"detector was built for ({field.shape[1] - self._NOISE_MARGIN} x "
                             f"{field.shape[0] - self._NOISE_MARGIN})")
        dy, dx = np.random.default_rng((int(self._config.noise_seed), self._camera_id, int(key))).integers(
            0, self._NOISE_MARGIN, size=2)
        noisy = field[dy:dy + height, dx:dx + width] + rgb.astype(np.int16)
        return np.clip(noisy, 0, 255, out=noisy)

    def detect(self, rgb: np.ndarray, key: float = 0.0) -> np.ndarray:
        """The ``detection`` vector of the image ``rgb`` (height, width, >= 3) in frame ``key``
        (its image noise): what the output port computes (also used by a render worker)."""
        rgb = rgb[..., :3]
        if self._config.noise_std > 0:
            rgb = self.noisy_rgb(rgb, key)
        return detect_blob(rgb, self._config).to_vector()

    def _calc_detection(self, context, output):
        image = self._image_port.Eval(context)
        key = float(eval_finite(self, self._key_port, context)[0]) if self._config.noise_std > 0 else 0.0
        output.SetFromVector(self.detect(image.data, key))


@dataclasses.dataclass
class StereoTriangulatorConfig:
    """Frame rate and consistency checks of a :class:`StereoTriangulator` (lengths in m)."""

    period: float = 1.0 / 30.0
    max_ray_gap: float = 0.02
    """A pair whose rays pass farther apart than this is not one object (e.g. two different
    blobs, or a blob cut by an occluder in one image): invalid frame."""
    min_depth: float = 0.03
    max_depth: float = 3.0
    """Estimates outside [min_depth, max_depth] along either ray are invalid."""
    object_radius: float = 0.0
    """> 0: the object is a sphere of this radius, and a frame is invalid ("occluded") when a blob
    has fewer than ``min_fill`` times the pixels of that sphere's image at the estimate
    (:func:`drake_dmp.stereo.sphere_image_area` with the believed cameras): a partly hidden
    object (a hand in front of it) moves its centroid before it disappears. 0: no check."""
    min_fill: float = 0.0
    """The fraction of the expected area a blob must fill (with object_radius > 0). Unoccluded
    rendered blobs fill a little less than all of it (VTK's tessellated sphere is a little
    smaller than the sphere): 0.8 passes them all over the workspace (tests/test_camera.py)."""

    def validate(self) -> None:
        for name in ("period", "max_ray_gap", "min_depth", "max_depth"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"StereoTriangulatorConfig.{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.object_radius, (int, float)) and math.isfinite(self.object_radius)
                and self.object_radius >= 0):
            raise ValueError(f"StereoTriangulatorConfig.object_radius must be finite and >= 0, got "
                             f"{self.object_radius!r}")
        if not (isinstance(self.min_fill, (int, float)) and 0 <= self.min_fill <= 1):
            raise ValueError(f"StereoTriangulatorConfig.min_fill must be in [0, 1], got {self.min_fill!r}")
        if self.max_depth <= self.min_depth:
            raise ValueError(f"StereoTriangulatorConfig.max_depth ({self.max_depth}) must exceed min_depth "
                             f"({self.min_depth})")


#: Values of the triangulator's ``status`` output (why the latest frame is invalid).
TRIANGULATION_STATUS = {"ok": 0, "no_detection": 1, "ray_gap": 2, "depth": 3, "geometry": 4, "occluded": 5}


class StereoTriangulator(PortAccessors, LeafSystem):
    """Triangulates two blob detections with the believed calibration, at the camera period.

    .. pydrake_system::

        name: StereoTriangulator
        input_ports:
        - detection_left
        - detection_right
        output_ports:
        - p_CO_estimated
        - valid
        - frame_index
        - ray_gap
        - status
        - fill

    Inputs: :class:`BlobDetector` ``detection`` vectors (5) of the left and right camera. A frame
    is valid when both detections are valid and finite, the midpoint triangulation
    (:meth:`drake_dmp.stereo.StereoRig.triangulate` of ``rig``) succeeds with a ray gap <=
    ``max_ray_gap``, both ray lengths in [min_depth, max_depth] and (with ``object_radius`` > 0)
    both blobs fill at least ``min_fill`` of the sphere's expected image; else the estimate is held.
    A non-finite entry in a detection (u, v, valid) is a dropped frame too (documented safe
    behaviour, never an error); the outputs stay finite.

    Discrete state, copied to the outputs (no direct feedthrough):

    * ``p_CO_estimated`` (3, m, in the rig's frame C): the last valid estimate,
    * ``valid`` (1): 1 if the latest frame was valid,
    * ``frame`` (5): [frame_index (frames taken so far), ray_gap of the latest frame (m, -1
      without two valid detections or without a triangulation), status (:data:`TRIANGULATION_STATUS`),
      valid frames so far, fill (the smaller of the two blobs' fill of the expected sphere image;
      -1 when not computed)]; outputs ``frame_index`` ([0]), ``ray_gap`` ([1]), ``status`` ([2]) and
      ``fill`` ([4]).

    Frames are taken by a periodic update at t = k * period (k >= 0) and by an initialization
    event at t = 0 (so that an estimate exists before the first step; it counts as a frame).
    The default held estimate (before any valid frame) is ``initial_estimate``; use
    :meth:`set_estimate` to set another one in a context.
    """

    def __init__(self, rig: stereo.StereoRig, config: StereoTriangulatorConfig | None = None, *,
                 initial_estimate=(0.2, -0.13, 0.0)):
        super().__init__()
        config = StereoTriangulatorConfig() if config is None else config
        if not isinstance(rig, stereo.StereoRig):
            raise ValueError(f"StereoTriangulator: rig must be a drake_dmp.stereo.StereoRig, got {type(rig).__name__}")
        if not isinstance(config, StereoTriangulatorConfig):
            raise ValueError(f"StereoTriangulator: config must be a StereoTriangulatorConfig, got "
                             f"{type(config).__name__}")
        config.validate()
        initial = np.asarray(initial_estimate, dtype=float).reshape(-1)
        if initial.shape != (3,) or not np.all(np.isfinite(initial)):
            raise ValueError(f"StereoTriangulator: initial_estimate must be 3 finite numbers, got {initial_estimate!r}")
        self._rig = rig
        self._config = copy.deepcopy(config)
        self._left_port = self.DeclareVectorInputPort("detection_left", DETECTION_SIZE)
        self._right_port = self.DeclareVectorInputPort("detection_right", DETECTION_SIZE)
        self._estimate_index = self.DeclareDiscreteState(BasicVector(initial))
        self._valid_index = self.DeclareDiscreteState(BasicVector([0.0]))
        self._frame_index = self.DeclareDiscreteState(BasicVector([0.0, -1.0, 1.0, 0.0, -1.0]))
        self.DeclareStateOutputPort("p_CO_estimated", self._estimate_index)
        self.DeclareStateOutputPort("valid", self._valid_index)
        ticket = {self.discrete_state_ticket(self._frame_index)}
        for name, entry in (("frame_index", 0), ("ray_gap", 1), ("status", 2), ("fill", 4)):
            self.DeclareVectorOutputPort(name, 1, lambda context, output, entry=entry: output.SetFromVector(
                context.get_discrete_state(self._frame_index).value()[entry:entry + 1]), prerequisites_of_calc=ticket)
        self.DeclareInitializationDiscreteUpdateEvent(update=self._take_frame)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=config.period, offset_sec=0.0, update=self._take_frame)
        self.DeclareForcedDiscreteUpdateEvent(self._take_frame)

    @property
    def rig(self) -> stereo.StereoRig:
        """The believed calibration."""
        return self._rig

    @property
    def config(self) -> StereoTriangulatorConfig:
        return copy.deepcopy(self._config)

    def set_estimate(self, context, p_CO) -> None:
        """Sets the held estimate (3, m) in this system's ``context`` (before Simulator.Initialize:
        what readers see until the first valid frame)."""
        self.ValidateContext(context)
        p = np.asarray(p_CO, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"StereoTriangulator.set_estimate: p_CO must be 3 finite numbers, got {p_CO!r}")
        context.SetDiscreteState(int(self._estimate_index), p)

    def triangulate(self, left, right) -> tuple[np.ndarray | None, float, int]:
        """(p_CO or None, ray_gap (-1 if not computed), status) of one pair of detection vectors
        (a pure function of them; what each frame does)."""
        p, gap, status, _ = self._triangulate(left, right)
        return p, gap, status

    def _triangulate(self, left, right):
        cfg = self._config
        if not (math.isfinite(left[0] + left[1] + left[2] + right[0] + right[1] + right[2])
                and left[2] > 0.5 and right[2] > 0.5):
            return None, -1.0, TRIANGULATION_STATUS["no_detection"], -1.0
        try:
            result = self._rig.triangulate(left[:2], right[:2])
        except ValueError:  # parallel rays or a point behind a camera: no consistent depth
            return None, -1.0, TRIANGULATION_STATUS["geometry"], -1.0
        gap = float(result.ray_gap)
        if gap > cfg.max_ray_gap:
            return None, gap, TRIANGULATION_STATUS["ray_gap"], -1.0
        depths = (float(result.depth_left), float(result.depth_right))
        if min(depths) < cfg.min_depth or max(depths) > cfg.max_depth:
            return None, gap, TRIANGULATION_STATUS["depth"], -1.0
        fill = -1.0
        if cfg.object_radius > 0:
            try:
                fill = min(float(detection[3]) / float(stereo.sphere_image_area(camera, result.p_CO, cfg.object_radius))
                           for detection, camera in ((left, self._rig.left), (right, self._rig.right)))
            except ValueError:  # the estimate is inside the object's radius of a camera
                return None, gap, TRIANGULATION_STATUS["geometry"], -1.0
            if not math.isfinite(fill):
                fill = -1.0
            if fill < cfg.min_fill:
                return None, gap, TRIANGULATION_STATUS["occluded"], fill
        return result.p_CO, gap, TRIANGULATION_STATUS["ok"], fill

    def _take_frame(self, context, discrete_state):
        left = self._left_port.Eval(context)
        right = self._right_port.Eval(context)
        p, gap, status, fill = self._triangulate(left, right)
        frame_index, _, _, n_valid, _ = context.get_discrete_state(self._frame_index).value()
        valid = p is not None
        if valid:
            discrete_state.get_mutable_vector(self._estimate_index).SetFromVector(p)
        discrete_state.get_mutable_vector(self._valid_index).SetFromVector([1.0 if valid else 0.0])
        discrete_state.get_mutable_vector(self._frame_index).SetFromVector(
            [frame_index + 1.0, gap, float(status), n_valid + (1.0 if valid else 0.0), fill])


class PositionedGeometry(PortAccessors, LeafSystem):
    """A SceneGraph source with one coloured shape at a position (the object, an occluder, a
    distractor): seen by the cameras (perception role) and by Meshcat (illustration role).

    .. pydrake_system::

        name: PositionedGeometry
        input_ports:
        - p_WO (optional)
        output_ports:
        - geometry_pose
        - p_WO

    The shape's frame is at ``p_WO`` (3, m, in SceneGraph's world W) with the fixed orientation
    ``R_WO`` of the constructor. If the ``p_WO`` input is connected (or fixed) its value is used;
    otherwise the numeric parameter ``p_WO_default`` (set with :meth:`set_position`). A non-finite
    ``p_WO`` input is a NonFiniteInputError. Connect ``geometry_pose`` to
    ``scene_graph.get_source_pose_port(system.source_id)`` (done by
    :func:`~drake_dmp.systems.builders.add_positioned_geometry`). The ``p_WO`` output is the
    position in use. With ``scene_graph=None`` nothing is registered and there is no
    ``geometry_pose`` port: the object is drawn by a render worker's own scene
    (:class:`StereoCapture` reads ``p_WO``), and the main SceneGraph does not update its pose at
    every plant step.
    """

    def __init__(self, scene_graph, *, name: str, shape, rgba, p_WO=(0.0, 0.0, -10.0), R_WO=None):
        super().__init__()
        p = np.asarray(p_WO, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"PositionedGeometry '{name}': p_WO must be 3 finite numbers, got {p_WO!r}")
        color = np.asarray(rgba, dtype=float).reshape(-1)
        if color.shape != (4,) or np.any(color < 0) or np.any(color > 1):
            raise ValueError(f"PositionedGeometry '{name}': rgba must be 4 numbers in [0, 1], got {rgba!r}")
        self.set_name(name)
        self._R_WO = None if R_WO is None else RigidTransform(R_WO, np.zeros(3)).rotation()
        self._p_port = self.DeclareVectorInputPort("p_WO", 3)
        self._p_param = self.DeclareNumericParameter(BasicVector(p))
        prerequisites = {self._p_port.ticket(), self.numeric_parameter_ticket(NumericParameterIndex(self._p_param))}
        self.DeclareVectorOutputPort("p_WO", 3, lambda context, output: output.SetFromVector(self.position(context)),
                                     prerequisites_of_calc=prerequisites)
        self.source_id = self.frame_id = self.geometry_id = None
        if scene_graph is None:
            return
        self.source_id = scene_graph.RegisterSource(name)
        self.frame_id = scene_graph.RegisterFrame(self.source_id, GeometryFrame(f"{name}_frame"))
        self.geometry_id = scene_graph.RegisterGeometry(self.source_id, self.frame_id,
                                                        GeometryInstance(RigidTransform(), shape, f"{name}_geometry"))
        perception = PerceptionProperties()
        perception.AddProperty("phong", "diffuse", Rgba(*color))
        perception.AddProperty("label", "id", RenderLabel(int(self.geometry_id.get_value()) % 30000 + 1))
        scene_graph.AssignRole(self.source_id, self.geometry_id, perception)
        illustration = IllustrationProperties()
        illustration.AddProperty("phong", "diffuse", Rgba(*color))
        scene_graph.AssignRole(self.source_id, self.geometry_id, illustration)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc_pose,
                                       prerequisites_of_calc=prerequisites)

    def set_position(self, context, p_WO) -> None:
        """Sets ``p_WO_default`` (3, m) in this system's context (used while ``p_WO`` is unconnected)."""
        self.ValidateContext(context)
        p = np.asarray(p_WO, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"PositionedGeometry.set_position: p_WO must be 3 finite numbers, got {p_WO!r}")
        context.get_mutable_numeric_parameter(self._p_param).SetFromVector(p)

    def position(self, context) -> np.ndarray:
        """The position the shape is at in ``context``."""
        if self._p_port.HasValue(context):
            return eval_finite(self, self._p_port, context).copy()
        return context.get_numeric_parameter(self._p_param).CopyToVector()

    def _calc_pose(self, context, output):
        p = self.position(context)
        X = RigidTransform(p) if self._R_WO is None else RigidTransform(self._R_WO, p)
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self.frame_id, X)


#: The detection a render worker's capture gives before the first capture (no image yet).
NO_DETECTION = np.array([-1.0, -1.0, 0.0, 0.0, 0.0])


def _spec_key(spec) -> str:
    return hashlib.sha1(pickle.dumps(spec, protocol=4)).hexdigest()


class RenderWorker:
    """A child Python process that renders the stereo pair and detects the blobs for
    :class:`StereoCapture` systems, on another core than the simulation (Drake's
    ``RgbdSensorAsync`` does this on a thread, which Drake's VTK engine does not support: every
    render from a worker thread fails with ``eglMakeCurrent`` error 12290).

    The worker builds, per scene spec (:class:`~drake_dmp.systems.builders.stereo.RenderWorkerSpec`),
    the same plant, head (RgbdSensors on the VTK renderer, BlobDetectors) and coloured objects as
    the diagram, and answers "detect" requests: plant positions q, object positions and the frame's
    noise key -> the two ``detection`` vectors, computed by :meth:`BlobDetector.detect` on the
    rendered images. A pure function of the request: results are kept by request (the last 4)
    and a request asked for twice is answered from them, so a run's numbers do not depend on
    timing. Requests and replies are pickles over the child's stdin/stdout (``subprocess``: works
    inside a process pool's workers too); the child exits at end of input. One worker per process
    (:func:`shared_render_worker`) serves every capture system in turn."""

    _KEEP = 4
    _MAX_PENDING = 8

    def __init__(self):
        self._proc = None
        self._pending = collections.deque()  # (kind, key) of the requests sent whose reply is not read, in order
        self._results = collections.OrderedDict()  # request key -> (2, 5) detections
        self._known = {}  # spec key -> (spec, the expected info: validated when the configure reply comes)
        self._configured = set()  # spec keys the running process has built
        self.requests = 0  # detect requests sent (for tests: the renders are 2 per request)

    def _start(self) -> None:
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
        self._proc = subprocess.Popen(
            [sys.executable, "-c", "import os; replies = os.dup(1); os.dup2(2, 1); "  # prints go to stderr, not replies
             "from drake_dmp.systems.builders.stereo import render_worker_main; render_worker_main(replies)"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self._pending.clear()
        self._configured = set()

    def start(self) -> None:
        """Starts the render process now if it is not running (it imports pydrake in the
        background: call it early, and the first frame does not wait for that)."""
        if not self.alive():
            self._start()

    def cpu_seconds(self) -> float:
        """The render process's CPU time so far (s; user + system, from /proc; nan if unknown)."""
        if not self.alive():
            return float("nan")
        try:
            with open(f"/proc/{self._proc.pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return float("nan")

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def _send(self, message) -> None:
        if not self.alive():
            raise RuntimeError("RenderWorker: the render process is not running")
        pickle.dump(message, self._proc.stdin, protocol=4)
        self._proc.stdin.flush()

    def _read_one(self) -> None:
        kind, key = self._pending.popleft()
        try:
            reply = pickle.load(self._proc.stdout)
        except EOFError:
            code = self._proc.poll()
            self._proc = None
            raise RuntimeError(f"RenderWorker: the render process ended (exit code {code}) before answering a "
                               f"{kind!r} request; its stderr is above") from None
        if reply[0] == "error":
            raise RuntimeError(f"RenderWorker: the render process failed on a {kind!r} request: {reply[1]}")
        if kind == "configure":
            expected, info = self._known[key][1], reply[2]
            for name in ("positions", "perception"):
                if list(expected[name]) != list(info[name]):
                    raise ValueError(f"RenderWorker: the render scene's {name} differ from the diagram's (the worker "
                                     f"draws what its spec builds): worker {info[name]}, diagram {expected[name]}")
        else:
            self._results[key] = reply[2]
            while len(self._results) > self._KEEP:
                self._results.popitem(last=False)

    def configure(self, spec, *, expected: dict) -> str:
        """Sends ``spec`` (built by the worker now, while the caller goes on) and returns its key.
        ``expected``: {"positions": the plant's position names, "perception": the sorted names of
        the robot's perception geometries}; a worker scene that differs is a ValueError (raised
        when its reply is read, at the first detection)."""
        key = _spec_key(spec)
        self._known[key] = (spec, expected)
        self._ensure(key)
        return key

    def _ensure(self, key: str) -> None:
        if not self.alive():
            self._start()
        if key not in self._configured:
            self._send(("configure", key, self._known[key][0]))
            self._configured.add(key)
            self._pending.append(("configure", key))

    def submit(self, spec_key: str, request_key, q, objects: dict, frame_key: int) -> None:
        """Sends a detect request of the scene :meth:`configure` gave ``spec_key`` (the worker
        renders and detects while the caller goes on)."""
        if request_key in self._results or any(key == request_key for _, key in self._pending):
            return
        self._ensure(spec_key)
        while len(self._pending) >= self._MAX_PENDING:
            self._read_one()
        self._send(("detect", spec_key, np.asarray(q, dtype=float), {k: np.asarray(v, dtype=float)
                                                                      for k, v in objects.items()}, int(frame_key)))
        self._pending.append(("detect", request_key))
        self.requests += 1

    def result(self, spec_key: str, request_key, q, objects: dict, frame_key: int) -> np.ndarray:
        """The (2, 5) detections of a request (sent now if it was not), waiting for the worker."""
        if request_key not in self._results:
            self.submit(spec_key, request_key, q, objects, frame_key)
            while request_key not in self._results:
                self._read_one()
        return self._results[request_key]

    def close(self) -> None:
        if self.alive():
            try:
                self._proc.stdin.close()
                self._proc.wait(timeout=10)
            except Exception:  # noqa: BLE001  (a worker that does not end is killed)
                self._proc.kill()
        self._proc = None


_SHARED_WORKER = None


def shared_render_worker() -> RenderWorker:
    """The process's one :class:`RenderWorker` (started on first use, closed at exit)."""
    global _SHARED_WORKER
    if _SHARED_WORKER is None:
        _SHARED_WORKER = RenderWorker()
        atexit.register(_SHARED_WORKER.close)
    return _SHARED_WORKER


class StereoCapture(PortAccessors, LeafSystem):
    """The stereo head's images and detections, rendered in a :class:`RenderWorker` with a latency.

    .. pydrake_system::

        name: StereoCapture
        input_ports:
        - state
        - p_WO_<object> (one per scene object)
        output_ports:
        - detection_left
        - detection_right
        - capture_time

    ``state``: the plant's state (its first ``num_positions`` entries, q, pose the robot in the
    worker's copy of the scene); ``p_WO_<name>`` (3, world): where each coloured object is
    (e.g. a :class:`PositionedGeometry`'s ``p_WO`` output). A capture takes them at t = (k + 1) *
    ``period`` - ``latency`` (k >= 0; 0 < latency <= period) into the discrete state ``capture`` =
    [index (captures so far - 1; -1 before the first), t_capture, q, p_WO of each object] and sends
    them to the worker, which renders and detects while the simulation goes on. An initialization
    event takes capture 0 at t = 0 as well, so the triangulator's periodic frame at t = 0 sees the
    start (as if the scene had been still before it); every later frame k sees the world at
    k * period - latency. The outputs
    ``detection_left`` / ``detection_right`` (5, as :class:`BlobDetector`'s) are the detections of
    the latest capture (:data:`NO_DETECTION` before the first; the image noise of frame key =
    capture index), a pure function of ``capture``: read at the frame k + 1 of a
    :class:`StereoTriangulator` with the same period, they are the world as it was ``latency``
    earlier (a real camera's exposure-to-processing delay). Reading them waits for the worker if it
    has not finished. ``capture_time`` (1): t_capture (-1 before the first).
    """

    def __init__(self, spec, *, expected: dict, num_positions: int, state_size: int, object_names,
                 period: float, latency: float, worker: RenderWorker | None = None):
        super().__init__()
        for name, value in (("period", period), ("latency", latency)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"StereoCapture: {name} must be a finite number > 0, got {value!r}")
        if latency > period * (1 + 1e-9):
            raise ValueError(f"StereoCapture: latency ({latency}) must not exceed the period ({period}): a frame's "
                             f"detections arrive before the next capture")
        if not 0 < int(num_positions) <= int(state_size):
            raise ValueError(f"StereoCapture: need 0 < num_positions ({num_positions}) <= state_size ({state_size})")
        self._spec = spec
        self._worker = shared_render_worker() if worker is None else worker
        self._spec_key = self._worker.configure(spec, expected=expected)
        self._expected = expected
        self._nq = int(num_positions)
        self._names = tuple(object_names)
        self._state_port = self.DeclareVectorInputPort("state", int(state_size))
        self._object_ports = [self.DeclareVectorInputPort(f"p_WO_{name}", 3) for name in self._names]
        size = 2 + self._nq + 3 * len(self._names)
        initial = np.zeros(size)
        initial[:2] = -1.0
        self._capture_index = self.DeclareDiscreteState(BasicVector(initial))
        ticket = {self.discrete_state_ticket(self._capture_index)}
        for side, row in (("left", 0), ("right", 1)):
            self.DeclareVectorOutputPort(f"detection_{side}", DETECTION_SIZE,
                                         lambda context, output, row=row: output.SetFromVector(
                                             self.detections(context)[row]), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("capture_time", 1, lambda context, output: output.SetFromVector(
            context.get_discrete_state(self._capture_index).value()[1:2]), prerequisites_of_calc=ticket)
        offset = period - latency if latency < period * (1 - 1e-9) else 0.0
        self._period, self._latency = float(period), float(latency)
        self.DeclareInitializationDiscreteUpdateEvent(update=self._capture)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period, offset_sec=offset, update=self._capture)

    @property
    def latency(self) -> float:
        return self._latency

    @property
    def spec(self):
        """What the render worker builds (a :class:`~drake_dmp.systems.builders.stereo.RenderWorkerSpec`)."""
        return self._spec

    @property
    def worker(self) -> RenderWorker:
        return self._worker

    def _request(self, capture: np.ndarray):
        q = capture[2:2 + self._nq]
        p = capture[2 + self._nq:].reshape(-1, 3)
        objects = {name: p[i] for i, name in enumerate(self._names)}
        return (self._spec_key, capture.tobytes()), q, objects, int(capture[0])

    def _capture(self, context, discrete_state):
        q = eval_finite(self, self._state_port, context)[:self._nq]
        p = [eval_finite(self, port, context) for port in self._object_ports]
        index = context.get_discrete_state(self._capture_index).value()[0]
        capture = np.concatenate([[index + 1.0, context.get_time()], q, *p])
        discrete_state.get_mutable_vector(self._capture_index).SetFromVector(capture)
        key, q, objects, frame_key = self._request(capture)
        self._worker.submit(self._spec_key, key, q, objects, frame_key)

    def detections(self, context) -> np.ndarray:
        """The (2, 5) detections (left, right) of the latest capture in ``context``."""
        capture = context.get_discrete_state(self._capture_index).value().copy()
        if capture[0] < 0:
            return np.stack([NO_DETECTION, NO_DETECTION])
        key, q, objects, frame_key = self._request(capture)
        return self._worker.result(self._spec_key, key, q, objects, frame_key)
