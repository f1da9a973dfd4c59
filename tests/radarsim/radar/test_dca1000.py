import numpy as np
import pytest

from radarsim.radar.dca1000 import cube_to_words, read_bin, words_to_cube, write_bin


def test_write_read_is_bit_exact(tmp_path, np_rng):
    cube = (np_rng.integers(-32768, 32768, (3, 6, 4, 64)) + 1j * np_rng.integers(-32768, 32768, (3, 6, 4, 64)))
    path = tmp_path / "adc_data.bin"
    write_bin(path, cube[:2])
    write_bin(path, cube[2:], append=True)
    back = read_bin(path, chirps_per_frame=6, rx=4, samples=64)
    assert back.shape == cube.shape and np.array_equal(back, cube.astype(np.complex64))
    assert path.stat().st_size == cube.size * 4


def test_ti_interleaving():
    """I0 I1 Q0 Q1 per pair of samples, RX0's samples first."""
    cube = np.array([1 + 5j, 2 + 6j, 3 + 7j, 4 + 8j]).reshape(1, 1, 2, 2)  # rx0: 1+5j, 2+6j; rx1: 3+7j, 4+8j
    assert cube_to_words(cube).tolist() == [1, 2, 5, 6, 3, 4, 7, 8]


def test_errors(tmp_path):
    with pytest.raises(ValueError, match="exceed int16"):
        cube_to_words(np.full((1, 1, 1, 2), 40000 + 0j))
    path = tmp_path / "short.bin"
    path.write_bytes(b"\x00" * 100)
    with pytest.raises(ValueError, match="short.bin: .* not whole frames"):
        read_bin(path, chirps_per_frame=3)


def test_frames_of_tdm_loops_read_as_openradar_organizes_them(np_rng):
    """A capture of 2 frames × 4 loops × 3 TX chirps: each frame's words, reshaped as OpenRadar's
    ``DCA1000.organize`` does (I of two samples, then their Q; [loops · TX, RX, samples]), give the
    cube's chirps in loop-major order, and so does ``words_to_cube``."""
    frames, loops, tx, rx, samples = 2, 4, 3, 4, 8
    cube = (np_rng.integers(-32768, 32768, (frames, loops * tx, rx, samples))
            + 1j * np_rng.integers(-32768, 32768, (frames, loops * tx, rx, samples)))
    words = cube_to_words(cube)
    assert words.size == frames * loops * tx * rx * samples * 2
    for f, raw_frame in enumerate(words.reshape(frames, -1)):
        organized = np.zeros(len(raw_frame) // 2, dtype=complex)
        organized[0::2] = raw_frame[0::4] + 1j * raw_frame[2::4]
        organized[1::2] = raw_frame[1::4] + 1j * raw_frame[3::4]
        by_loop = organized.reshape(loops, tx, rx, samples)
        for loop in range(loops):
            assert np.array_equal(by_loop[loop], cube[f, loop * tx:(loop + 1) * tx])
    assert np.array_equal(words_to_cube(words, loops * tx, rx, samples, frames), cube.astype(np.complex64))
