"""Shared utilities of every layer: argument validation, the event sequences a stride can run, and atomic
file output."""
