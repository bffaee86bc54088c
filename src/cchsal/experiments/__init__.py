"""Reproductions of the paper's figures, Table 1 and experiments (see ``cchsal reproduce``)."""
