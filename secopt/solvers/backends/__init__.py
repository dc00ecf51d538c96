"""LP back-ends: the scaled average-cost LP and one adapter per solver (Clarabel
directly, any other through cvxpy), each with its status table."""
