"""Realism knobs of a generated dataset: dotted names (``office.<OfficeConfig field>``,
``receiver.<RECEIVER_KNOBS>``, ``radar.<RadarConfig field>``, ``material.<library material>.<MATERIAL_KNOBS>``,
``tracer.<TRACER_KNOBS>``),
their tuned defaults, and the check of a name."""

from __future__ import annotations

#: receiver impairments a dataset may override or randomise (``receiver.<name>``)
RECEIVER_KNOBS = ("leakage_db", "leakage_length_m", "phase_noise_rad_rms", "channel_gain_rms_db",
                  "channel_phase_rms_deg", "tx2_gain_db", "element_azimuth_exponent", "element_elevation_exponent")
#: per-material knobs (``material.<name>.<knob>``): a library material's complex permittivity × the
#: value (ε' and σ alike), after the ``office.*`` knobs; 1 = the datasheet's
MATERIAL_KNOBS = ("permittivity_scale",)
#: tracer knobs (``tracer.<name>``): ``polarisation_deg``, the antenna's linear polarisation
#: (``radarsim.propagation.tracing.TracerSettings``; unset = unpolarised)
TRACER_KNOBS = ("polarisation_deg",)
#: the knob groups, in the order a trajectory's knobs are recorded (``material`` and ``tracer`` only
#: when one is set, so that records of datasets made before they existed stay the same)
KNOB_GROUPS = ("office", "receiver", "radar")


#: Knob values that make synthetic radar frames look like real RadarHD captures: on by default,
#: ``realism_defaults=False`` (``--no-realism-defaults``) gives the datasheet physics. The receiver,
#: noise and permittivity values are the session-6 twin calibration's fit (``radarsim
#: twin-calibrate``, 20 Optuna trials, training walks 112 and 126); the noise figure is an effective
#: one (6.6 dB above the datasheet's 15 dB: the noise the model lacks); the element pattern's
#: elevation exponent 8.1 is a beam a little narrower than cos⁶; roughness × 4.1 and diffuse × 4.2
#: are the same fit's. Session 9 found a wide lobe with a small Lambertian share (``--set
#: office.roughness_scale=14 --set office.diffuse_scale=0.25``) more realistic by every
#: distribution statistic (realism distance 2.305 → 1.621 and 1.882 → 1.498 on fresh seeds 79 and
#: 80, two-sample 87 → 73 % and 91 → 85 %) but a worse source of pretraining data: synthetic-only
#: networks on it scored 0.598 / 0.481 m on real validation walks against 0.552 / 0.448 for these
#: values (two training seeds each), so these stay the defaults (README "Realism, session 9").
#: Session 10: the element's azimuth exponent 3 instead of the fit's 1.3. With the 10.5 dBi peak and
#: cos^8.1 in elevation, cos^1.3 radiates 1.33× the power it accepts (``CosinePattern.radiation_efficiency``);
#: cos^3 gives 0.96, a ±37° beam at −3 dB. On twins of training walks it moves the brightest pixel
#: from 31° to 19° off boresight (real 16°), and it was no worse pretraining data on real validation
#: walks (README "Realism, session 10").
#: Session 11: the shipped training captures (and test walks 117–139) behave as if TX2 were off:
#: the brightest return's azimuth lobe is 13–15 columns wide, a four-element row's, and their
#: peak-row profile matches TX2 ≥ 20 dB down with 10° / 0–1 dB of channel mismatch
#: (``benchmarks/azimuth_beam.py``), not the 47° / 1.9 dB the fit had used to widen an eight-element
#: row's beam. So TX2 −40 dB, 10°, 1 dB: two-sample 87.5 → 80.6 % on seed 77 (real vs real 79.0 %),
#: pretraining then fine-tuning on two real walks level on the other twelve, synthetic-only networks
#: 0.07 m worse there (README "Realism, session 11"). A board with TX2 on (test walks 227–250,
#: your own captures): ``--set receiver.tx2_gain_db=0``.
REALISM_DEFAULTS: dict[str, float] = {
    "office.roughness_scale": 4.1,
    "office.diffuse_scale": 4.2,
    "office.permittivity_scale": 1.5,
    "receiver.channel_phase_rms_deg": 10.0,
    "receiver.channel_gain_rms_db": 1.0,
    "receiver.tx2_gain_db": -40.0,
    "receiver.element_azimuth_exponent": 3.0,
    "receiver.element_elevation_exponent": 8.1,
    "radar.noise_figure_db": 21.6,
}


def knob_names() -> dict[str, set[str]]:
    """Group → the knob names it accepts."""
    from dataclasses import fields

    from radarsim.radar.config import RadarConfig
    from radarsim.scene.materials import default_library
    from radarsim.scene.office import OfficeConfig

    numeric = {"float", "int", "bool", float, int, bool}  # not the seed, the floor's or ceiling's material names
    return {"office": {f.name for f in fields(OfficeConfig) if f.type in numeric} - {"seed"},
            "receiver": set(RECEIVER_KNOBS), "radar": set(RadarConfig.model_fields),
            "material": {f"{m}.{k}" for m in default_library() if not m.startswith("itu_") for k in MATERIAL_KNOBS},
            "tracer": set(TRACER_KNOBS)}


def knob_default(key: str) -> float:
    """The datasheet value of knob ``key`` (its field's default in ``OfficeConfig``,
    ``ReceiverOptions`` or ``RadarConfig``), without the realism defaults; NaN for
    ``tracer.polarisation_deg`` (unpolarised)."""
    from radarsim.radar.config import RadarConfig
    from radarsim.radar.synthesis import ReceiverOptions
    from radarsim.scene.office import OfficeConfig

    check_knobs({key: None})
    group, _, name = key.partition(".")
    if group == "material":
        return 1.0
    if group == "tracer":
        return float("nan")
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
            raise ValueError(f"unknown knob {key!r}: use office.<OfficeConfig field>, receiver.<{receiver}>, "
                             f"radar.<RadarConfig field>, material.<library material>.permittivity_scale or "
                             f"tracer.polarisation_deg (e.g. {known}, radar.noise_figure_db, "
                             f"material.plasterboard.permittivity_scale, tracer.polarisation_deg=90)")
    return values


def group_knobs(values: dict[str, float]) -> dict[str, dict[str, float]]:
    """``{"office.clutter": 1.0, …}`` → ``{"office": {"clutter": 1.0}, "receiver": {}, "radar": {}}``."""
    grouped: dict[str, dict[str, float]] = {group: {} for group in KNOB_GROUPS}
    for key, value in values.items():
        group, _, name = key.partition(".")
        grouped.setdefault(group, {})[name] = value
    return grouped
