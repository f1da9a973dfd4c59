import numpy as np
from PIL import Image
from typer.testing import CliRunner

from radarapps.sim_cli import app
from radarsim.propagation.paths import point_target_paths
from radarsim.radar.antenna import awr1843boost, isotropic_pattern
from radarsim.radar.config import RadarConfig
from radarsim.radar.dca1000 import write_bin
from radarsim.radar.dsp import frame_to_radarhd_image
from radarsim.radar.synthesis import ReceiverOptions, Synthesizer

runner = CliRunner()


def test_capture_to_images_uses_the_same_dsp(tmp_path):
    config = RadarConfig()
    synth = Synthesizer(config, awr1843boost(pattern=isotropic_pattern()), ReceiverOptions(seed=1))
    frames = [point_target_paths([[4.0, y, 0.0]], 1.0, config.wavelength_m) for y in (-1.0, 1.5)]
    cube = synth.cube(frames, chirps="all")
    write_bin(tmp_path / "adc_data.bin", cube)
    (tmp_path / "radar.cfg").write_text(config.to_ti_cfg())
    result = runner.invoke(app, ["bin2images", str(tmp_path / "adc_data.bin"), "--out", str(tmp_path / "ds"),
                                 "--traj", "5", "--cfg", str(tmp_path / "radar.cfg")])
    assert result.exit_code == 0, result.output
    image = np.asarray(Image.open(tmp_path / "ds" / "radar" / "R_5_1.png"))
    assert np.array_equal(image, frame_to_radarhd_image(cube[1]))


def test_bad_cfg_exits_with_the_line(tmp_path):
    (tmp_path / "bad.cfg").write_text("profileCfg 0 77 10\n")
    result = runner.invoke(app, ["config", "--cfg", str(tmp_path / "bad.cfg")])
    assert result.exit_code == 2 and "bad.cfg:1: profileCfg needs 14 values" in result.output


def test_config_prints_derived_values():
    result = runner.invoke(app, ["config"])
    assert result.exit_code == 0 and "4.216 cm" in result.output and "±4.44 m/s" in result.output


def test_generate_knob_options_parse_and_fail_clearly():
    from radarapps.sim_cli import parse_knob_ranges, parse_knobs

    assert parse_knobs(["office.clutter=1", "radar.noise_figure_db=20"]) == {"office.clutter": 1.0,
                                                                             "radar.noise_figure_db": 20.0}
    assert parse_knob_ranges(["office.roughness_scale=0.5:2"]) == {"office.roughness_scale": (0.5, 2.0)}
    result = runner.invoke(app, ["generate", "--out", "unused", "--set", "office.clutter"])
    assert result.exit_code != 0 and "NAME=VALUE" in result.output
    result = runner.invoke(app, ["generate", "--out", "unused", "--set", "office.colour=1"])
    assert result.exit_code == 2 and "unknown knob 'office.colour'" in result.output


def test_inspect_two_sample_needs_a_second_dataset(tmp_path):
    from tests.conftest import write_tiny_dataset

    write_tiny_dataset(tmp_path / "a", {"1": 3})
    result = runner.invoke(app, ["inspect", str(tmp_path / "a"), "--two-sample", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "--two-sample needs --against" in result.output


def test_generate_reads_a_config_file_and_given_options_override_it(tmp_path):
    """--config FILE sets GenerateConfig; only the options given on the command line replace its
    values (--seed's default does not undo the file's seed), --set adds to its knob table, and the
    resolved config is written to OUT/generate.json."""
    import json

    (tmp_path / "generate.toml").write_text(
        'preset = "single_room"\nseed = 3\nframes = 2\ntrajectories = 1\nrays = 20000\nmax_depth = 2\n'
        'workers = 1\n\n[overrides]\n"office.clutter" = 0.5\n')
    out = tmp_path / "ds"
    result = runner.invoke(app, ["generate", "--config", str(tmp_path / "generate.toml"), "--out", str(out),
                                 "--frames", "3", "--set", "radar.noise_figure_db=20"])
    assert result.exit_code == 0, result.output
    record = json.loads((out / "generate.json").read_text())
    assert record["seed"] == 3 and record["preset"] == "single_room" and record["frames"] == 3
    assert record["out"] == str(out) and record["workers"] == 1
    assert record["overrides"] == {"office.clutter": 0.5, "radar.noise_figure_db": 20.0}
    assert sorted(p.name for p in (out / "radar").iterdir()) == ["R_900_0.png", "R_900_1.png", "R_900_2.png"]
    import hashlib

    config_file = tmp_path / "generate.toml"
    assert record["input_sha256"] == {str(config_file): hashlib.sha256(config_file.read_bytes()).hexdigest()}
    assert "radarsim: 3 frame pairs to generate (1 trajectory): about " in result.output
    # the file is on record, but a rerun is compared on its settings: a new comment changes nothing
    config_file.write_text("# the same settings\n" + config_file.read_text())
    result = runner.invoke(app, ["generate", "--config", str(config_file), "--out", str(out), "--frames", "3",
                                 "--set", "radar.noise_figure_db=20"])
    assert result.exit_code == 0, result.output
    assert not (out / ".staging").exists()


def test_generate_config_file_errors_name_the_key_and_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('seed = 1\nframez = 4\n')
    result = runner.invoke(app, ["generate", "--config", str(path), "--out", str(tmp_path / "ds")])
    assert result.exit_code == 2 and "bad.toml: unknown key 'framez'" in result.output
    path.write_text('frames = 0\n')
    result = runner.invoke(app, ["generate", "--config", str(path), "--out", str(tmp_path / "ds")])
    assert result.exit_code == 2 and "bad.toml: frames:" in result.output
    result = runner.invoke(app, ["generate", "--frames", "2"])
    assert result.exit_code == 2 and "give --out" in result.output
    assert not (tmp_path / "ds").exists()


def test_failed_trajectories_exit_1(tmp_path, monkeypatch):
    import radarsim.dataset.generate as generate_module

    def fails(config, progress=True, config_file=None, notify=None):
        raise generate_module.TrajectoryError({"901": "ValueError: bad scene"}, finished=1)

    monkeypatch.setattr(generate_module, "generate", fails)
    result = runner.invoke(app, ["generate", "--out", str(tmp_path / "ds")])
    assert result.exit_code == 1 and "trajectory 901: ValueError: bad scene" in result.output


def test_generate_help_shows_the_knob_registrys_examples_and_ranges():
    """The --set / --randomise help is made from the knob registry: its units, ranges and tuned values."""
    import re

    from radarapps.sim_cli import RANDOMISE_EXAMPLES, SET_EXAMPLES
    from radarsim.dataset.knobs import knob

    result = runner.invoke(app, ["generate", "--help"], env={"COLUMNS": "2000"})
    assert result.exit_code == 0
    text = re.sub(r"\s+", " ", result.output)
    for name in RANDOMISE_EXAMPLES:
        k = knob(name)
        assert f"{name}={k.low:g}:{k.high:g} [{k.unit}]" in text
    for name in SET_EXAMPLES:
        k = knob(name)
        assert f"{name}=" in text and f"{k.low:g} to {k.high:g}]" in text
    rough = knob("office.roughness_scale")
    assert f"office.roughness_scale={rough.realism_default:g} [×, {rough.low:g} to {rough.high:g}]" in text
