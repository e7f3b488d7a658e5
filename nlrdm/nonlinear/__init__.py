"""The nonlinear stage: modal states, the candidate library of named effects, the regression of
Eq. 10, structure selection, and the identification pipeline.
"""
