"""Shared utilities of every layer: argument validation and atomic file output."""
