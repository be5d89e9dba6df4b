"""Contracts between components: port declarations, frames and units, read by FMUs, SSP files and tests."""
