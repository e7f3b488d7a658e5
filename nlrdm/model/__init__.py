"""The extended modal model (Eq. 15): terms of a modal restoring force, identified modal
equations, and their coupled model; what the nonlinear stage produces and the simulation runs.
"""
