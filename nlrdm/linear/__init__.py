"""The linear stage: FRFs, poles (PolyMAX), the modal model, force appropriation (MMIF), which
modes are nonlinear (homogeneity), stepped sine, free decay, and the test signals.
"""
