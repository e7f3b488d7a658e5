"""Where an identified model fails, which physical effect it is missing, and the ladder.
"""
