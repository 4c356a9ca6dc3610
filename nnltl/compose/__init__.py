"""Compositions of controllers: the composition and search contracts, edge rules, the verifier, tubes, validation."""
