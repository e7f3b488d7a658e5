"""Figures. The caller chooses the matplotlib backend (the CLI and the report use Agg).
"""
