"""The readable planners, kept only as the oracle while the compiled ones are restructured."""
