"""Realism knobs of a generated dataset: dotted names (``office.<OfficeConfig field>``,
``receiver.<RECEIVER_KNOBS>``, ``radar.<RadarConfig field>``), their tuned defaults, and the check
of a name."""

from __future__ import annotations

#: receiver impairments a dataset may override or randomise (``receiver.<name>``)
RECEIVER_KNOBS = ("leakage_db", "leakage_length_m", "phase_noise_rad_rms", "channel_gain_rms_db",
                  "channel_phase_rms_deg", "element_azimuth_exponent", "element_elevation_exponent")
#: the knob groups, in the order a trajectory's knobs are recorded
KNOB_GROUPS = ("office", "receiver", "radar")


#: Knob values that make synthetic radar frames look like real RadarHD captures (chosen by
#: ``benchmarks/realism_sweep.py`` against the real training set, see docs/architecture.md):
#: on by default, ``realism_defaults=False`` (``--no-realism-defaults``) gives the datasheet physics.
#: Best of 30 candidates over four rounds (realism distance 2.24 → 1.27). The noise figure is an
#: effective one: 10 dB above the AWR1843 datasheet's 15 dB, standing for the noise sources the
#: model lacks (LO phase noise skirts, spurs, interference).
REALISM_DEFAULTS: dict[str, float] = {
    "office.roughness_scale": 3.0,
    "office.diffuse_scale": 2.0,
    "receiver.channel_phase_rms_deg": 60.0,
    "receiver.channel_gain_rms_db": 3.0,
    "radar.noise_figure_db": 25.0,
}


def knob_names() -> dict[str, set[str]]:
    """Group → the knob names it accepts."""
    from dataclasses import fields

    from radarsim.radar.config import RadarConfig
    from radarsim.scene.office import OfficeConfig

    return {"office": {f.name for f in fields(OfficeConfig)} - {"seed"}, "receiver": set(RECEIVER_KNOBS),
            "radar": set(RadarConfig.model_fields)}


def knob_default(key: str) -> float:
    """The datasheet value of knob ``key`` (its field's default in ``OfficeConfig``,
    ``ReceiverOptions`` or ``RadarConfig``), without the realism defaults."""
    from radarsim.radar.config import RadarConfig
    from radarsim.radar.synthesis import ReceiverOptions
    from radarsim.scene.office import OfficeConfig

    check_knobs({key: None})
    group, _, name = key.partition(".")
    owner = {"office": OfficeConfig, "receiver": ReceiverOptions, "radar": RadarConfig}[group]
    return float(getattr(owner(), name))


def check_knobs(values: dict) -> dict:
    """``values`` unchanged when every key names a knob; else ``ValueError`` naming the key."""
    groups = knob_names()
    for key in values:
        group, _, name = key.partition(".")
        if group not in groups or name not in groups[group]:
            known = ", ".join(f"{g}.{n}" for g in ("office", "receiver") for n in sorted(groups[g]))
            receiver = "|".join(RECEIVER_KNOBS)
            raise ValueError(f"unknown knob {key!r}: use office.<OfficeConfig field>, receiver.<{receiver}> or "
                             f"radar.<RadarConfig field> (e.g. {known}, radar.noise_figure_db)")
    return values


def group_knobs(values: dict[str, float]) -> dict[str, dict[str, float]]:
    """``{"office.clutter": 1.0, …}`` → ``{"office": {"clutter": 1.0}, "receiver": {}, "radar": {}}``."""
    grouped: dict[str, dict[str, float]] = {group: {} for group in KNOB_GROUPS}
    for key, value in values.items():
        group, _, name = key.partition(".")
        grouped[group][name] = value
    return grouped
