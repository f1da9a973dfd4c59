"""Analysis of datasets: statistics (``radarsim inspect``), the realism distance and the
classifier two-sample test."""
