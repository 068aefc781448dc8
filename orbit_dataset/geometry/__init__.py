"""Geometry (pure numpy/scipy): rotations and rigid poses, pinhole and equirectangular
camera models, view rotations, the rig's cube faces. Conventions: :mod:`orbit_dataset.conventions`.
"""


from orbit_dataset.geometry.camera import (
    CubeFace,
    check_intrinsics,
    cube_faces,
    equirect_pixels_from_rays,
    hfov_from_intrinsics,
    intrinsics_from_hfov,
    lonlat_from_rays,
    pinhole_pixels_from_rays,
    pixel_grid,
    rays_from_equirect_pixels,
    rays_from_lonlat,
    rays_from_pinhole_pixels,
    scale_intrinsics,
    vfov_from_intrinsics,
    view_rotation,
    world_from_camera,
)
from orbit_dataset.geometry.rotations import (
    check_pose,
    check_rotation,
    invert_pose,
    make_pose,
    nearest_rotation,
    pose_from_quaternion_translation,
    quaternion_from_rotation,
    quaternion_translation_from_pose,
    random_rotations,
    rotation_angle,
    rotation_from_quaternion,
    rotation_from_ypr,
    ypr_from_rotation,
)

__all__ = [
    "CubeFace", "check_intrinsics", "check_pose", "check_rotation", "cube_faces",
    "rays_from_equirect_pixels", "equirect_pixels_from_rays", "hfov_from_intrinsics",
    "intrinsics_from_hfov", "invert_pose", "rays_from_lonlat", "make_pose", "nearest_rotation",
    "rays_from_pinhole_pixels", "pinhole_pixels_from_rays", "pixel_grid",
    "pose_from_quaternion_translation", "quaternion_from_rotation",
    "quaternion_translation_from_pose", "random_rotations", "lonlat_from_rays", "rotation_angle",
    "rotation_from_quaternion", "rotation_from_ypr", "scale_intrinsics", "vfov_from_intrinsics",
    "view_rotation", "world_from_camera", "ypr_from_rotation"
]
