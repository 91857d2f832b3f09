"""Benchmarks behind ``teleop-studio bench ...``: they print a table and write flat JSON."""
