"""Offline evaluation of the correspondence models: the seed's protocol, metrics, tables and figures."""
