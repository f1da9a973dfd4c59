"""Datasets, in the order a trajectory meets them: ``knobs`` and ``config`` (what decides a
dataset), ``seeds``, ``world`` (profile, scene, trajectory), ``pipeline`` (the per-frame stages),
``writer`` (staging, publishing, resume, records), ``runners`` (this process, local processes,
Ray); ``generate`` is the entry point and ``stress`` the matched sweeps."""
