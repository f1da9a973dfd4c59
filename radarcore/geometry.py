"""RadarHD image geometry (conventions doc, section 2) and the polar → Cartesian step of the
published evaluation (section 4). NumPy only: shared by real and synthetic data, by the metric
and by the simulator's image writer.
"""

from __future__ import annotations

import numpy as np

MAX_RANGE_M = 10.8  #: largest range shown in a RadarHD image [m]
RANGE_BINS = 256  #: image rows (range) of every RadarHD image
RADAR_AZIMUTH_BINS = 64  #: columns of a radar image
LIDAR_AZIMUTH_BINS = 512  #: columns of a lidar image and of a prediction
RADAR_SHAPE = (RANGE_BINS, RADAR_AZIMUTH_BINS)
LIDAR_SHAPE = (RANGE_BINS, LIDAR_AZIMUTH_BINS)

#: range of image row r [m], ``[256]``
RANGE_GRID_M = np.linspace(0.0, MAX_RANGE_M, RANGE_BINS)
#: azimuth of radar image column c [deg], ``[64]``
RADAR_AZIMUTH_GRID_DEG = np.linspace(-90.0, 90.0, RADAR_AZIMUTH_BINS)
#: azimuth of lidar / prediction column c [deg], ``[512]``
LIDAR_AZIMUTH_GRID_DEG = np.linspace(-90.0, 90.0, LIDAR_AZIMUTH_BINS)
#: Cartesian image rows: forward distance x [m], ``[256]``
CART_X_GRID_M = np.linspace(0.0, MAX_RANGE_M, RANGE_BINS)
#: Cartesian image columns: lateral distance y [m], ``[512]``
CART_Y_GRID_M = np.linspace(-MAX_RANGE_M, MAX_RANGE_M, LIDAR_AZIMUTH_BINS)

# The original evaluation computes cos as sqrt(1 - sin^2) on a meshgrid; the same float
# operations are kept so that bin edges round exactly as they did there.
_SIN_GRID = np.sin(LIDAR_AZIMUTH_GRID_DEG * np.pi / 180)
_POLAR_X_M = RANGE_GRID_M[:, None] * np.sqrt(1 - _SIN_GRID[None, :] ** 2)  # (256, 512)
_POLAR_Y_M = RANGE_GRID_M[:, None] * _SIN_GRID[None, :]  # (256, 512)


def first_index_at_least(grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Index of the first ``grid`` entry >= each value; 0 where there is none.

    The "first index >= value" binning that RadarHD uses everywhere (``np.argmax(grid >= v)``),
    including its quirk of returning 0 for values beyond the last grid entry.
    ``grid`` must be ascending.
    """
    idx = np.searchsorted(grid, values, side="left")
    idx[idx >= len(grid)] = 0
    return idx


def last_write_wins(rows: np.ndarray, cols: np.ndarray, values: np.ndarray,
                    shape: tuple[int, int]) -> np.ndarray:
    """Image of ``shape`` with ``values`` written at (rows, cols) in order, the last write winning.

    NumPy's fancy assignment does not promise an order for repeated indices, so the last
    occurrence of each pixel is selected explicitly.
    """
    image = np.zeros(shape, dtype=values.dtype)
    if len(values) == 0:
        return image
    linear = rows.astype(np.int64) * shape[1] + cols
    _, first_from_end = np.unique(linear[::-1], return_index=True)
    keep = len(linear) - 1 - first_from_end
    image.flat[linear[keep]] = values[keep]
    return image


def polar_to_cartesian(polar_image: np.ndarray) -> np.ndarray:
    """Resample a 256 × 512 polar image onto the 256 × 512 Cartesian grid (conventions §4.1).

    Args:
        polar_image: ``[range 256, azimuth 512]`` any dtype; non-zero pixels are occupied.
    Returns:
        ``[x 256, y 512]`` same dtype: each non-zero polar pixel's value at the Cartesian pixel
        that holds its centre, the last in row-major order winning.
    """
    if polar_image.shape != LIDAR_SHAPE:
        raise ValueError(f"polar image must be {LIDAR_SHAPE}, got {polar_image.shape}")
    rows, cols = np.nonzero(polar_image)  # row-major order
    cart_rows = first_index_at_least(CART_X_GRID_M, _POLAR_X_M[rows, cols])
    cart_cols = first_index_at_least(CART_Y_GRID_M, _POLAR_Y_M[rows, cols])
    return last_write_wins(cart_rows, cart_cols, polar_image[rows, cols], LIDAR_SHAPE)


def cartesian_image_to_points(cart_image: np.ndarray, min_value: int = 1) -> np.ndarray:
    """Points of a Cartesian image after OpenCV's ``THRESH_TOZERO`` at ``min_value`` (§4.2–4.3).

    Returns:
        ``[n, 2]`` float64 (x, y) [m]; the single point (0, 0) when nothing survives.
    """
    rows, cols = np.nonzero(cart_image > min_value)
    if len(rows) == 0:
        return np.zeros((1, 2))
    return np.stack([CART_X_GRID_M[rows], CART_Y_GRID_M[cols]], axis=1)


def polar_image_to_points(polar_image: np.ndarray) -> np.ndarray:
    """The published evaluation's point cloud of a 256 × 512 polar image: ``[n, 2]`` (x, y) [m]."""
    return cartesian_image_to_points(polar_to_cartesian(polar_image))


def points_to_polar_image(x_m: np.ndarray, y_m: np.ndarray, values: np.ndarray,
                          azimuth_bins: int) -> np.ndarray:
    """Write points into a RadarHD polar image (conventions §7 steps 6–9 and §8 steps 2–4).

    Args:
        x_m, y_m: ``[n]`` sensor-frame coordinates [m] (x forward, y left).
        values: ``[n]`` intensities in [0, 1], already normalised.
        azimuth_bins: 64 for a radar image, 512 for a lidar image.
    Returns:
        ``[256, azimuth_bins]`` uint8 image, ``uint8(value × 255)``, last write wins. Points
        outside 0 < r <= 10.8 m must have been removed by the caller (the limits differ between
        radar and lidar).
    """
    r = np.sqrt(x_m**2 + y_m**2)
    azimuth_deg = np.degrees(np.arctan2(y_m, x_m))
    grid = np.linspace(-90.0, 90.0, azimuth_bins)
    rows = first_index_at_least(RANGE_GRID_M, r)
    cols = first_index_at_least(grid, azimuth_deg)
    image = last_write_wins(rows, cols, np.asarray(values, dtype=np.float64),
                            (RANGE_BINS, azimuth_bins))
    return (image * 255).astype(np.uint8)
