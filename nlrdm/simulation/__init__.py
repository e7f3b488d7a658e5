"""Compiled time integration of modal equations and extended modal models (RK4).
"""
