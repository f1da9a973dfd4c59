"""Office presets shipped with radarsim (the repository's scenes/ folder)."""
