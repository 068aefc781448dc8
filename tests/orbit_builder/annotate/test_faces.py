"""orbit_builder.annotate.faces: the cut faces are the renderer's pixels, grey faces give COLMAP the
very features it extracts from the RGB faces (checked by COLMAP itself), and a feature mask lands on
each face where its rays say."""

from __future__ import annotations

import cv2
import numpy as np
import pycolmap
import pytest

from orbit_builder.annotate.faces import cut_faces, cut_masks, frame_name, read_mask
from orbit_dataset.errors import InvalidInputError
from orbit_dataset.geometry.camera import pixel_grid, rays_from_pinhole_pixels
from orbit_dataset.render import EquirectSource, Projector
from orbit_dataset.synthetic import parse_synthetic_url, render_frame

URL = "synthetic://faces?seed=3&w=1024&h=512&fps=6&frames=3&tags=none"
SIZE = 160


def _frames():
    spec = parse_synthetic_url(URL)
    return [(i / spec.fps, render_frame(spec, i)) for i in range(spec.n_frames)]


def _keypoints(db_path, image_dir, names):
    ext = pycolmap.FeatureExtractionOptions()
    ext.num_threads = 1
    ext.use_gpu = False
    pycolmap.extract_features(str(db_path), str(image_dir), image_names=names, camera_mode=pycolmap.CameraMode.SINGLE,
                              extraction_options=ext, device=pycolmap.Device.cpu)
    with pycolmap.Database.open(str(db_path)) as db:
        return {im.name: (db.read_keypoints(im.image_id), db.read_descriptors(im.image_id).data)
                for im in db.read_all_images()}


def test_cut_faces_are_the_renderers_pixels_and_grey_gives_colmap_the_same_features(tmp_path):
    frames = _frames()
    grey = cut_faces(frames, tmp_path / "g" / "images", tmp_path / "g" / "crops", face_size=SIZE)
    rgb = cut_faces(frames, tmp_path / "c" / "images", tmp_path / "c" / "crops", face_size=SIZE, color=True)
    assert grey.names == [frame_name(i) for i in range(3)] and np.allclose(grey.times, [0, 1 / 6, 2 / 6])
    # RGB faces: exactly a fresh Projector's render of each face (maps planned once, reused per frame)
    for k, (_, img) in enumerate(frames):
        for f in grey.faces:
            want = Projector(f.intrinsics(SIZE), SIZE, SIZE).render(EquirectSource(img), f.rig_from_view)
            got = cv2.cvtColor(cv2.imread(str(tmp_path / "c" / "images" / f.name / frame_name(k))), cv2.COLOR_BGR2RGB)
            np.testing.assert_array_equal(got, want)
    g = cv2.imread(str(tmp_path / "g" / "images" / "front" / frame_name(1)), cv2.IMREAD_UNCHANGED)
    assert g.ndim == 2 and g.dtype == np.uint8
    # COLMAP's SIFT on the grey files = on the RGB files: keypoints and descriptors bit for bit
    names = [f"{f.name}/{frame_name(k)}" for f in grey.faces for k in range(3)]
    a = _keypoints(tmp_path / "g.db", tmp_path / "g" / "images", names)
    b = _keypoints(tmp_path / "c.db", tmp_path / "c" / "images", names)
    assert set(a) == set(names) and all(len(a[n][0]) > 50 for n in names)
    for n in names:
        np.testing.assert_array_equal(a[n][0], b[n][0])
        np.testing.assert_array_equal(a[n][1], b[n][1])
    # the crops are grey whatever ``color`` says
    assert cv2.imread(str(tmp_path / "c" / "crops" / "left" / frame_name(0)), cv2.IMREAD_UNCHANGED).ndim == 2


def test_mask_is_cut_onto_each_face_where_its_rays_point(tmp_path):
    """An equirect mask black below the horizon: a face pixel is masked exactly where its ray (camera
    rays rotated into the rig, -y up) points down, away from a thin band around the horizon."""
    H = 256
    mask = np.full((H, 2 * H), 255, np.uint8)
    mask[H // 2:] = 0  # latitude < 0 (docs/conventions.md: lat = pi (0.5 - (v + 0.5) / H))
    cv2.imwrite(str(tmp_path / "mask.png"), mask)
    cut = cut_faces(_frames()[:1], tmp_path / "images", tmp_path / "crops", face_size=SIZE, crop_size=96)
    fractions = cut_masks(tmp_path / "mask.png", tmp_path / "masks", cut)
    assert set(cut.face_masks) == {"front", "right", "back", "left"} and set(cut.crop_masks) == {"right", "back", "left"}
    for views, size, files in ((cut.faces, SIZE, cut.face_masks), (cut.crops, 96, cut.crop_masks)):
        for v in views:
            got = cv2.imread(files[v.name], cv2.IMREAD_UNCHANGED)
            assert got.shape == (size, size) and set(np.unique(got)) <= {0, 255}
            rays = rays_from_pinhole_pixels(pixel_grid(size, size), v.intrinsics(size)) @ np.asarray(v.rig_from_view).T
            down, clear = rays[..., 1] > 0, np.abs(rays[..., 1]) > 0.02
            np.testing.assert_array_equal(got[clear] == 0, down[clear])
            key = f"{'faces' if views is cut.faces else 'crops'}/{v.name}"
            assert fractions[key] == pytest.approx(0.5, abs=0.02)


def test_bad_masks_are_refused_with_the_reason(tmp_path):
    cv2.imwrite(str(tmp_path / "tiny.png"), np.zeros((2, 6), np.uint8))
    with pytest.raises(InvalidInputError, match="6x2.*at least 8x4"):
        read_mask(tmp_path / "tiny.png")
    cv2.imwrite(str(tmp_path / "stretched.png"), np.zeros((36, 64), np.uint8))  # 16:9: the whole sphere too
    assert read_mask(tmp_path / "stretched.png").shape == (36, 64)
    with pytest.raises(FileNotFoundError, match="not found"):
        read_mask(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(InvalidInputError, match="cannot decode"):
        read_mask(tmp_path / "junk.png")
