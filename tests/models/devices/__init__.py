"""Tests of the lab device models (issue 5)."""
