"""Evaluation: metrics and their aggregation over suites."""
