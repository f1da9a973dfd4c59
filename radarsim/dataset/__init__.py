"""Datasets: the per-frame pipeline, the writer (staging, resume), local and Ray runners, stress
sweeps."""
