"""The gust-load-alleviation study (``python -m comparisons.gla.study``) and data tools."""
