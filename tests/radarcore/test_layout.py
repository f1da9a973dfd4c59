"""The dataset layout: names and the patterns that read them back agree, for every image folder
and for predictions."""

import pytest

from radarcore.layout import (
    FRAME_PATTERNS,
    IMAGE_DIRS,
    frame_glob,
    frame_name,
    lidar_name,
    multipath_name,
    parse_frame_name,
    parse_prediction_filename,
    prediction_filename,
    radar_name,
)


def test_names_of_the_published_layout():
    assert radar_name("117", 5) == "R_117_5.png"
    assert lidar_name("117", 5) == "L_117_5.png"
    assert multipath_name("117", 5) == "M_117_5.png"
    assert prediction_filename(7, "117", 5) == "007_117_5_pred.png"


@pytest.mark.parametrize("folder", IMAGE_DIRS)
@pytest.mark.parametrize("traj", ["900", "my_walk_2", "a"])
def test_names_parse_back(folder, traj):
    name = frame_name(folder, traj, 12)
    assert parse_frame_name(folder, name) == (traj, 12)
    assert FRAME_PATTERNS[folder].match(name)
    others = [f for f in IMAGE_DIRS if f != folder]
    assert all(parse_frame_name(f, name) is None for f in others)
    from fnmatch import fnmatch

    assert fnmatch(name, frame_glob(folder, traj)) and not fnmatch(frame_name(folder, traj + "x", 12),
                                                                   frame_glob(folder, traj))


def test_prediction_names_parse_back():
    assert parse_prediction_filename(prediction_filename(40, "my_walk_2", 99)) == (40, "my_walk_2", 99)
    assert parse_prediction_filename("R_1_2.png") is None
