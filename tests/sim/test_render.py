"""Block-adaptive ray casting draws the same image as casting a ray through every pixel."""

from __future__ import annotations

import numpy as np
import pytest

from semnav.geometry import Pose2D, se3_from_pose2d
from sim.camera import CameraConfig
from sim.render import Renderer, RenderResult
from sim.spec import ObjectSpec, PartSpec, SpawnSpec, WorldSpec
from sim.world import World


def assert_same_image(full: RenderResult, fast: RenderResult, max_odd_px: int = 5) -> None:
    """Masks equal; depth and incidence to float rounding; colour equal but for a few pixels.

    The odd pixels are ties the two ways settle differently: a pixel centre on a texel
    boundary (the closed-form barycentrics differ from Embree's in the last bits) or two
    coplanar faces of different colours (z-fighting, where Embree's pick is arbitrary).
    """
    assert np.array_equal(full.instance_id, fast.instance_id)
    assert np.array_equal(full.class_id, fast.class_id)
    assert np.array_equal(full.depth_m > 0, fast.depth_m > 0)
    hit = full.depth_m > 0
    assert np.allclose(fast.depth_m[hit], full.depth_m[hit], rtol=1e-5, atol=1e-6)
    assert np.allclose(fast.cos_incidence, full.cos_incidence, atol=1e-4)
    odd = np.abs(full.color.astype(np.int16) - fast.color).max(axis=-1) > 1
    assert odd.sum() <= max_odd_px


CAM = CameraConfig(mount_rpy_rad=(0, 0, 0))  # at (0.12, 0, 0.45) in base_link, looking along x


def at_pixel(u: float, v: float, depth_m: float) -> tuple[float, float, float]:
    """The point of ``map`` that the robot at the origin sees at pixel (u, v), ``depth_m`` away."""
    k = CAM.intrinsics()
    x, _, z = CAM.mount_xyz_m
    return x + depth_m, -(u - k.cx) / k.fx * depth_m, z - (v - k.cy) / k.fy * depth_m


def thin_things_world() -> World:
    """A wall with things thinner than a pixel and a half in front of it, centred between the
    corner rays of 4 and 8 px blocks (pixel 4k + 2): a pole 1.1 px wide, a ball of 1.4 px
    and a rod 0.7 px high. No corner ray sees them."""
    px, py, _ = at_pixel(202, 0, 4.08)
    bx, by, bz = at_pixel(402, 222, 4.5)
    sx, sy, sz = at_pixel(300, 182, 5.1)
    spec = WorldSpec(
        name="thin_things", spawn=SpawnSpec(pose=(0, 0, 0)),
        static=[PartSpec(name="wall", box=(0.1, 8, 3), pose=(6.0, 0, 1.5, 0, 0, 0)),
                PartSpec(name="floor", box=(8, 8, 0.02), pose=(3, 0, -0.01, 0, 0, 0))],
        objects=[
            ObjectSpec(name="pole", label="baseball bat", parts=[PartSpec(box=(0.01, 0.01, 1.5))],
                       pose=(px, py, 0.75, 0, 0, 0)),
            ObjectSpec(name="ball", label="sports ball", shape="ball", size=(0.014, 0.014, 0.014),
                       pose=(bx, by, bz - 0.007, 0, 0, 0)),
            ObjectSpec(name="rod", label="book", parts=[PartSpec(box=(0.01, 1.2, 0.006))],
                       pose=(sx, sy, sz - 0.003, 0, 0, 0)),
        ])
    return World.from_spec(spec)


@pytest.mark.parametrize("block_px", [4, 8])
def test_objects_smaller_than_a_block_are_drawn(block_px: int) -> None:
    world = thin_things_world()
    T = se3_from_pose2d(Pose2D(0, 0, 0)) @ CAM.T_base_camera()
    full = Renderer.from_world(world, block_px=1).render(T, CAM.intrinsics())
    fast_renderer = Renderer.from_world(world, block_px=block_px)
    fast = fast_renderer.render(T, CAM.intrinsics())
    for instance in (1, 2, 3):
        assert (full.instance_id == instance).sum() > 0  # each thing is in view ...
    assert np.all(full.instance_id[::4, ::4] == 0)  # ... and no corner ray sees it
    assert_same_image(full, fast)
    assert fast_renderer.last_cast_fraction < 0.5


def test_the_apartment_renders_the_same_with_blocks(apartment: World) -> None:
    cam = CameraConfig()
    full = Renderer.from_world(apartment, block_px=1)
    fast = Renderer.from_world(apartment)
    poses = [apartment.spawn_pose, *[Pose2D(o.center_m[0] - 1.2, o.center_m[1] + 0.3, 0.2)
                                     for o in apartment.objects[::8]]]
    split = 0
    for pose in poses:
        T = se3_from_pose2d(pose) @ cam.T_base_camera()
        assert_same_image(full.render(T, cam.intrinsics()), fast.render(T, cam.intrinsics()))
        assert fast.last_cast_fraction < 0.7
        split += fast.last_split_blocks
    assert split > 100  # blocks that one edge crosses are shaded from its two sides, not cast


def test_interpenetrating_tilted_boxes_render_the_same_with_blocks() -> None:
    """Boxes at random sizes and tilts that cut into each other and the floor: where two of them
    meet there is a visible boundary with no mesh edge, next to edges that split blocks."""
    rng = np.random.default_rng(3)
    parts = [PartSpec(name="floor", box=(8, 8, 0.02), pose=(3, 0, -0.01, 0, 0, 0), color=(120, 140, 90)),
             PartSpec(name="wall", box=(0.1, 8, 3), pose=(6.0, 0, 1.5, 0, 0, 0), color=(200, 190, 170))]
    for k in range(30):
        size = rng.uniform(0.05, 1.2, 3)
        pose = (rng.uniform(1.2, 6.0), rng.uniform(-2.5, 2.5), rng.uniform(0.0, 1.5), *rng.uniform(-0.6, 0.6, 3))
        parts.append(PartSpec(name=f"box{k}", box=tuple(size), pose=pose,
                              color=tuple(int(c) for c in rng.integers(30, 250, 3))))
    world = World.from_spec(WorldSpec(name="tilted", spawn=SpawnSpec(pose=(0, 0, 0)), static=parts))
    full, fast = Renderer.from_world(world, block_px=1), Renderer.from_world(world)
    split = 0
    for yaw in (-0.4, 0.0, 0.35):
        T = se3_from_pose2d(Pose2D(0.0, 0.0, yaw)) @ CAM.T_base_camera()
        assert_same_image(full.render(T, CAM.intrinsics()), fast.render(T, CAM.intrinsics()))
        split += fast.last_split_blocks
    assert split > 100


def test_any_image_size_and_a_camera_inside_geometry(box_room: World) -> None:
    """Sizes that are not a multiple of the block; a camera inside a wall sees its inner faces."""
    cam = CameraConfig(width=150, height=97, mount_rpy_rad=(0, 0.3, 0))
    for pose in (Pose2D(1.0, 2.0, 0.7), Pose2D(0.0, 3.0, 0.1)):  # the second stands in the west wall
        T = se3_from_pose2d(pose) @ cam.T_base_camera()
        for block_px in (3, 16):
            assert_same_image(Renderer.from_world(box_room, block_px=1).render(T, cam.intrinsics()),
                              Renderer.from_world(box_room, block_px=block_px).render(T, cam.intrinsics()))


def test_block_size_is_checked(box_room: World) -> None:
    with pytest.raises(ValueError, match="block_px must be 1..64"):
        Renderer.from_world(box_room, block_px=0)


def test_a_box_is_six_planar_patches_and_twelve_watched_edges() -> None:
    import trimesh

    from sim.render import edges_and_patches

    box = trimesh.creation.box((1.0, 2.0, 0.5))
    tris = np.asarray(box.faces, np.int64)
    tri_v = np.asarray(box.vertices, np.float64)[tris]
    no_tex = np.full(len(tris), -1, np.int32)
    edges, patch = edges_and_patches(tris, tri_v, np.zeros((len(tris), 3, 2), np.float32), no_tex)
    assert len(np.unique(patch)) == 6 and len(edges) == 12  # the face diagonals hide nothing
    # the same box textured, the UVs of each triangle its own (not one affine map per face): no patches
    uv = np.tile(np.array([[0, 0], [1, 0], [0, 1]], np.float32), (len(tris), 1, 1))
    edges, patch = edges_and_patches(tris, tri_v, uv, np.zeros(len(tris), np.int32))
    assert len(np.unique(patch)) == 12 and len(edges) == 18
