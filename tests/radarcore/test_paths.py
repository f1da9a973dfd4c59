"""The one home of the shared folder's layout (radarcore.paths)."""

from pathlib import Path

from radarcore import paths


def test_radarhd_shared_points_at_another_shared_folder(tmp_path, monkeypatch):
    (tmp_path / paths.REAL_DATASET / "test").mkdir(parents=True)
    monkeypatch.setenv("RADARHD_SHARED", str(tmp_path))
    assert paths.shared_root() == tmp_path
    assert paths.real_split("test") == tmp_path / "data" / "radarhd_dataset5" / "test"
    assert paths.original_predictions() == tmp_path / "data" / "radarhd_original_pred"


def test_default_options_name_the_same_layout():
    assert Path(paths.DEFAULT_REAL_TRAIN) == Path("..") / paths.SHARED_DIR / paths.REAL_DATASET / "train"
    assert paths.DEFAULT_REAL_TEST == "../shared/data/radarhd_dataset5/test"  # as the configs record it
    assert paths.DEFAULT_ORIGINAL_PREDICTIONS == "../shared/data/radarhd_original_pred"
