"""Slip detection: labels, windows and features, metrics, aggregators, datasets, detectors."""
