"""Seeds of a generated dataset. Every random stream of trajectory ``k`` comes from
``SeedSequence([seed, k, stage(, frame)])``, so a trajectory's data do not depend on which process
or Ray node made it; the office's seed is the preset's + 1000 · seed + k (``world.office_seed``).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class SeedStage(IntEnum):
    """The stage a seed is for. The values enter the seed sequence: changing one changes the data."""

    WALK = 1  #: the walk's waypoints, speeds and stops
    STATIC = 2  #: which pose of the walk a static viewpoint keeps
    RECEIVER = 3  #: thermal and phase noise, channel mismatch
    LIDAR = 4  #: lidar range noise and dropouts
    TRACER = 5  #: the ray tracer, one stream per frame
    RANDOMISE = 6  #: the trajectory's draw of the randomised knobs


def stage_seed(seed: int, k: int, stage: SeedStage, *more: int) -> int:
    """The seed of ``stage`` of trajectory ``k`` (``more``: e.g. the frame index for the tracer)."""
    return int(np.random.SeedSequence([p & 0xFFFFFFFF for p in (seed, k, stage, *more)]).generate_state(1)[0])
