"""Which images each camera of an SfM run reads (:class:`CameraLayout`, one :class:`LayoutCamera` per
camera) and what one mapping run works on (:class:`MapperPlan`).

Without a rig there is one camera (key ``"camera"``, image names relative to the image folder);
with a :class:`~orbit_dataset.sfm.specs.RigSpec`, one per rig camera, in ``rig.cameras`` order
(key = its folder, image names ``<folder>/<frame file name>``; the same file name in every folder
is one frame). :func:`camera_layout` builds it and checks that every image exists.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from orbit_dataset.errors import InvalidInputError, OrbitFileNotFoundError
from orbit_dataset.sfm.specs import IMAGE_SUFFIXES, CameraSpec, RigSpec, SfmOptions


@dataclass(frozen=True)
class LayoutCamera:
    """One camera of a :class:`CameraLayout`.

    Attributes:
        key: ``"camera"`` without a rig, else the rig camera's folder name.
        spec: its :class:`CameraSpec` (None when a model's cameras are reused).
        prefix: what its image names start with (``""`` or ``"<folder>/"``).
        names: its image names relative to the image folder, in frame order.
    """

    key: str
    spec: CameraSpec | None
    prefix: str
    names: tuple[str, ...]

    @property
    def fixed(self) -> bool:
        """Its intrinsics are kept constant (``CameraSpec.fixed``; False without a spec)."""
        return self.spec is not None and self.spec.fixed


@dataclass(frozen=True)
class CameraLayout:
    """Every camera of an SfM run and the images it reads (see the module docstring)."""

    cameras: tuple[LayoutCamera, ...]

    def __iter__(self):
        return iter(self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, k: int) -> LayoutCamera:
        return self.cameras[k]

    @property
    def n_frames(self) -> int:
        """Frames (images per camera)."""
        return len(self.cameras[0].names) if self.cameras else 0

    @property
    def image_names(self) -> list[str]:
        """Every image name, camera after camera."""
        return [n for c in self.cameras for n in c.names]

    @property
    def all_fixed(self) -> bool:
        return all(c.fixed for c in self.cameras)

    @property
    def any_fixed(self) -> bool:
        return any(c.fixed for c in self.cameras)

    def images_of_frames(self, lo: int, hi: int) -> list[str]:
        """Image names of frames ``lo``..``hi - 1`` (frame order) of every camera."""
        return [n for c in self.cameras for n in c.names[lo:hi]]

    def without(self, known) -> CameraLayout:
        """The layout of the images not in ``known`` (cameras left with none are dropped)."""
        cams = [LayoutCamera(c.key, c.spec, c.prefix, tuple(n for n in c.names if n not in known))
                for c in self.cameras]
        return CameraLayout(tuple(c for c in cams if c.names))


def list_images(folder: Path) -> list[str]:
    """Sorted file names of the images directly in ``folder``."""
    if not folder.is_dir():
        raise OrbitFileNotFoundError(f"image folder {folder} does not exist")
    return sorted(p.name for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def camera_layout(image_dir: Path, cameras, rig: RigSpec | None, frames: Sequence[str] | None) -> CameraLayout:
    """The :class:`CameraLayout` of ``cameras`` (one :class:`CameraSpec`, shared, or one per rig
    camera; None when reusing a model's cameras gives None specs) over ``frames`` (default: every
    image of the folder, or of the first rig camera's folder).

    Raises:
        InvalidInputError: the wrong number of specs; OrbitFileNotFoundError: an image is missing.
    """
    image_dir = Path(image_dir)
    if cameras is None:
        cameras = [None] * (1 if rig is None else len(rig.cameras))
    if rig is None:
        if isinstance(cameras, CameraSpec):
            cameras = [cameras]
        if len(cameras) != 1 or not isinstance(cameras[0], (CameraSpec, type(None))):
            raise InvalidInputError("without a rig, give exactly one CameraSpec")
        names = list(frames) if frames is not None else list_images(image_dir)
        missing = [n for n in names if not (image_dir / n).is_file()]
        if missing:
            raise OrbitFileNotFoundError(f"{len(missing)} image(s) missing in {image_dir}, e.g. {missing[0]!r}")
        return CameraLayout((LayoutCamera("camera", cameras[0], "", tuple(names)),))
    if isinstance(cameras, CameraSpec):
        cameras = [cameras] * len(rig.cameras)
    if len(cameras) != len(rig.cameras) or not all(isinstance(c, (CameraSpec, type(None))) for c in cameras):
        raise InvalidInputError(f"give one CameraSpec (shared) or one per rig camera ({len(rig.cameras)}); "
                                f"got {len(cameras)}")
    names = list(frames) if frames is not None else list_images(image_dir / rig.names[0])
    layout = []
    for (folder, _), cam in zip(rig.cameras, cameras):
        missing = [n for n in names if not (image_dir / folder / n).is_file()]
        if missing:
            raise OrbitFileNotFoundError(f"rig camera {folder!r} lacks {len(missing)} frame(s) in "
                                         f"{image_dir / folder}, e.g. {missing[0]!r} (same file name = same frame)")
        layout.append(LayoutCamera(folder, cam, folder + "/", tuple(f"{folder}/{n}" for n in names)))
    return CameraLayout(tuple(layout))


@dataclass(frozen=True)
class MapperPlan:
    """What one mapping run (incremental, global or windowed) reads and where it writes.

    Attributes:
        database_path: the COLMAP database holding every image's features and verified matches.
        image_dir: the images' root folder.
        mapper_dir: scratch folder of the mapper (its models are read back from memory).
        options: the run's :class:`SfmOptions`.
        layout: the :class:`CameraLayout` of the images.
        camera_ids: camera key -> COLMAP camera id (from feature extraction).
        rig: the cameras are one rigid rig (its extrinsics are kept as given).
    """

    database_path: Path
    image_dir: Path
    mapper_dir: Path
    options: SfmOptions
    layout: CameraLayout
    camera_ids: dict
    rig: bool

    @property
    def fixed_camera_ids(self) -> list[int]:
        """COLMAP ids of the cameras whose intrinsics stay constant."""
        return [int(self.camera_ids[c.key]) for c in self.layout if c.fixed]

    @property
    def n_images(self) -> int:
        return len(self.layout.image_names)
