"""Maps from ROS bags: ROS 1, ROS 2 sqlite and MCAP, written with rosbags' writers and read back."""

import numpy as np
import pytest

pytest.importorskip("rosbags")

from egonav.geometry import PinholeCamera, Pose2D  # noqa: E402
from egonav.topomap import Frame, build_topomap  # noqa: E402
from egonav.topomap.bags import BagError, build_map_from_bags, open_bag, write_bag  # noqa: E402

CAMERA = PinholeCamera.from_fov(32, 24, 90.0)


def synthetic_frames(count=16, start_s=100.0, period_s=0.2):
    """A drive along a gentle arc (0.1 m per frame) with smooth images (JPEG keeps them close)."""
    rng = np.random.default_rng(3)
    u, v = np.meshgrid(np.arange(32), np.arange(24))
    frames = []
    for i in range(count):
        rgb = np.stack([(u * 8 + i * 5) % 256, (v * 10) % 256, np.full_like(u, 40 + i)], axis=2).astype(np.uint8)
        depth = (1.0 + 0.05 * u + 0.01 * i + rng.uniform(0, 0.01, u.shape)).astype(np.float32)
        depth[0, :3] = np.nan
        frames.append(Frame(rgb, np.round(depth * 1000).astype(np.float32) / 1000, (0.1 * i, 0.01 * i * i, 0.04 * i),
                            start_s + period_s * i))
    return frames


def bag_path(tmp_path, storage, name="drive"):
    return tmp_path / (f"{name}.bag" if storage == "ros1" else name)


@pytest.fixture(scope="module")
def simulator_frames():
    """The first 24 frames of the bedroom's mapping tour rendered at 160×120 (0.5 s apart), and that camera."""
    from egonav.sim.collect import CollectionConfig, tour_path, tour_poses
    from egonav.sim.freespace import FreeSpace
    from egonav.sim.layouts import generate_scene
    from egonav.sim.render import MujocoRenderer
    from egonav.sim.robot import RobotConfig

    robot = RobotConfig(width_px=160, height_px=120)
    scene = generate_scene("bedroom", 2)
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    poses = tour_poses(tour_path(scene, free, np.random.default_rng(0)), CollectionConfig())[:24]
    renderer = MujocoRenderer(scene, robot)
    views = [renderer.render(pose, labels=False) for pose in poses]
    return [Frame(v.rgb, v.depth, tuple(p), 10.0 + 0.5 * i) for i, (v, p) in enumerate(zip(views, poses))], robot.camera()


@pytest.mark.parametrize("storage", ["ros1", "sqlite3", "mcap"])
def test_a_bag_of_simulator_frames_gives_the_map_of_the_same_frames(tmp_path, storage, simulator_frames):
    frames, camera = simulator_frames
    path = write_bag(bag_path(tmp_path, storage), frames, camera, storage=storage)
    topomap, (recording,) = build_map_from_bags([path])
    direct = build_topomap([frames])
    assert topomap.num_nodes == direct.num_nodes and np.array_equal(topomap.edges, direct.edges)
    assert np.abs(topomap.poses - direct.poses).max() < 1e-9
    assert all(np.array_equal(a.rgb, b.rgb) for a, b in zip(topomap.views, direct.views))
    millimetre_rounding = 0.0005 + 1e-6  # half a millimetre, in float32
    assert max(np.nanmax(np.abs(a.depth - b.depth)) for a, b in zip(topomap.views, direct.views)) <= millimetre_rounding
    assert topomap.camera == camera
    assert recording.stats.frames == recording.stats.colour_frames == len(frames)


@pytest.mark.parametrize("storage", ["ros1", "mcap"])
def test_poses_from_tf_compose_the_chain_map_odom_base(tmp_path, storage):
    frames = synthetic_frames()
    path = write_bag(bag_path(tmp_path, storage), frames, CAMERA, storage=storage, pose_source="tf")
    topomap, _ = build_map_from_bags([path], pose_frame="map", base_frame="base_link")
    assert np.abs(topomap.poses - build_topomap([frames]).poses).max() < 1e-9
    odom, _ = build_map_from_bags([path], pose_frame="odom", base_frame="base_link")  # the same drive, offset
    first = Pose2D(*odom.poses[0])
    assert Pose2D(1.5, -0.5, 0.3) @ first == pytest.approx(Pose2D(*topomap.poses[0]))


def test_compressed_colour_and_depth_are_decoded(tmp_path):
    frames = synthetic_frames()
    path = write_bag(tmp_path / "c", frames, CAMERA, storage="sqlite3", compressed=True, depth_encoding="32FC1")
    topomap, (recording,) = build_map_from_bags([path])
    assert recording.topics.colour.endswith("/compressed") and recording.topics.depth.endswith("/compressedDepth")
    views, direct = topomap.views, build_topomap([frames]).views
    assert max(np.abs(a.rgb.astype(int) - b.rgb).mean() for a, b in zip(views, direct)) < 8.0  # JPEG
    assert max(np.nanmax(np.abs(a.depth - b.depth)) for a, b in zip(views, direct)) <= 0.0005


def test_depth_outside_the_tolerance_is_counted_not_guessed(tmp_path):
    path = write_bag(tmp_path / "late.bag", synthetic_frames(), CAMERA, depth_delay_s=0.05)
    with open_bag(path, depth_tolerance_s=0.02) as recording:
        assert list(recording.frames()) == []
        assert (recording.stats.without_depth, recording.stats.frames) == (16, 0)
    with open_bag(path, depth_tolerance_s=0.06) as recording:
        assert len(list(recording.frames())) == 16


def handmade_bag(path, colour_topics=("/front/image", "/rear/image"), frame_times=(1.0, 2.0, 3.0),
                 odometry_times=(1.0, 2.0, 3.0)):
    """A ROS 1 bag of 4×6 colour images on each of ``colour_topics`` and odometry moving 0.3 m/s along x,
    written with rosbags' writer."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    from egonav.rosmsg import odometry_message, rgb_to_image

    store = get_typestore(Stores.ROS1_NOETIC)
    types = store.types.__getitem__
    with Writer(path) as writer:
        cameras = [writer.add_connection(topic, "sensor_msgs/msg/Image", typestore=store) for topic in colour_topics]
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        for t in sorted(set(frame_times) | set(odometry_times)):
            if t in frame_times:
                for connection in cameras:
                    msg = rgb_to_image(types, np.zeros((4, 6, 3), np.uint8), t, "cam")
                    writer.write(connection, int(t * 1e9), store.serialize_ros1(msg, "sensor_msgs/msg/Image"))
            if t in odometry_times:
                msg = odometry_message(types, Pose2D(0.3 * t, 0, 0), t)
                writer.write(odom, int(t * 1e9), store.serialize_ros1(msg, "nav_msgs/msg/Odometry"))
    return path


def test_frames_outside_the_poses_time_span_are_counted(tmp_path):
    path = handmade_bag(tmp_path / "late-odometry.bag", ("/camera",), (1.0, 2.0, 3.0, 4.0), (2.5, 3.5, 4.0))
    with open_bag(path, pose_tolerance_s=0.1) as recording:
        frames = list(recording.frames())
    assert [f.timestamp_s for f in frames] == [3.0, 4.0]
    assert frames[0].pose == pytest.approx((0.9, 0.0, 0.0))  # interpolated between 2.5 and 3.5 s
    assert (recording.stats.without_pose, recording.stats.colour_frames) == (2, 4)


def test_ambiguous_topics_are_named_with_the_flag_that_chooses(tmp_path):
    path = handmade_bag(tmp_path / "two.bag")
    with pytest.raises(BagError, match="--colour-topic: /front/image, /rear/image"):
        open_bag(path)
    with open_bag(path, colour="/rear/image") as recording:
        assert recording.topics.depth is None and recording.camera is None
        assert [f.depth for f in recording.frames()] == [None, None, None]
    with pytest.raises(BagError, match="no colour image topic of that name"):
        open_bag(path, colour="/side/image")


def test_missing_pose_sources_are_explained(tmp_path):
    path = handmade_bag(tmp_path / "two.bag")
    with pytest.raises(BagError, match="no TF messages"):
        open_bag(path, colour="/rear/image", pose_frame="map", base_frame="base_link")
    with pytest.raises(BagError, match="both --pose-frame and --base-frame"):
        open_bag(path, colour="/rear/image", pose_frame="map")


def test_a_tf_chain_that_does_not_exist_names_the_frames(tmp_path):
    path = write_bag(tmp_path / "tf.bag", synthetic_frames(), CAMERA, pose_source="tf")
    with open_bag(path, pose_frame="map", base_frame="camera_link") as recording, \
            pytest.raises(BagError, match="no chain of frames from 'map' to 'camera_link'.*'base_link'"):
        list(recording.frames())


def test_paths_that_are_not_bags(tmp_path):
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(BagError, match="not a ROS bag"):
        open_bag(tmp_path / "notes.txt")
    with pytest.raises(BagError, match="no such bag"):
        open_bag(tmp_path / "missing.bag")
    (tmp_path / "bare.mcap").write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(BagError, match="metadata.yaml"):
        open_bag(tmp_path / "bare.mcap")
    (tmp_path / "broken.bag").write_bytes(b"#ROSBAG V2.0\nthis is not a bag")
    with pytest.raises(BagError, match="cannot be read as a ROS bag"):
        open_bag(tmp_path / "broken.bag")


def test_a_bag_is_never_overwritten(tmp_path):
    path = write_bag(tmp_path / "a.bag", synthetic_frames(4), CAMERA)
    with pytest.raises(FileExistsError, match="never overwritten"):
        write_bag(path, synthetic_frames(4), CAMERA)
    assert [p.name for p in tmp_path.iterdir()] == ["a.bag"]  # no staging debris
