"""The finite-horizon criterion: backward induction."""
