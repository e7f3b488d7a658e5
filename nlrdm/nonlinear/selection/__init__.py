"""Structure selection: the exhaustive search, branch and bound for large libraries, and the rules
that choose one model from the best-per-size front.
"""
