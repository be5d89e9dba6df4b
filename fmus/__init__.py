"""Thin FMUs: each module maps one interfaces/ component to a models/ function set; built with pythonfmu."""
