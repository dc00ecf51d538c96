"""Citations of the paper (Leong, Quevedo, Dolz, Dey; arXiv:1702.02785), by number and LaTeX label.

The paper numbers theorems, lemmas and remarks within sections (``Theorem 3.4``) and
equations consecutively. Messages and docstrings cite both, e.g. ``cite("stability_condition")``
gives ``"eq. (13) (stability_condition)"``, so that a reader can find the statement in either
the typeset paper or its source.

Examples
--------
>>> cite("infinite_horizon_unbounded_thm")
'Theorem 3.4 (infinite_horizon_unbounded_thm)'
"""

from __future__ import annotations

__all__ = ["REFERENCES", "cite"]

#: label -> number, in the paper's order
REFERENCES: dict[str, str] = {
    "state_eqn": "eq. (1)",
    "measurement_eqn": "eq. (2)",
    "f_defn": "eq. (5)",
    "S_defn": "eq. (6)",
    "finite_horizon_problem_full_CSI_alt": "eq. (7)",
    "J_fn_defn": "eq. (8)",
    "structural_thm_full_CSI_alt": "Theorem 3.3",
    "stability_condition": "eq. (13)",
    "infinite_horizon_unbounded_thm": "Theorem 3.4",
    "lambda_e_condition_infinite_horizon": "eq. (14)",
    "belief_vector": "eq. (15)",
    "finite_horizon_problem_partial_CSI_alt": "eq. (16)",
    "Jhat_fn_defn": "eq. (17)",
    "belief_discret_remark": "Remark 4.1",
    "fixed_Pi_e_thm_partial_CSI_alt": "Theorem 4.2",
    "directed_mutual_info": "eq. (19)",
    "finite_horizon_problem_full_CSI": "eq. (20)",
    "structural_thm_full_CSI": "Theorem 5.1",
    "logdet_lemma": "Lemma 5.2",
    "infinite_horizon_problem_full_CSI": "eq. (21)",
    "infinite_horizon_upper_bound_lemma": "Lemma 5.3",
    "infinite_horizon_lower_bound_lemma": "Lemma 5.4",
    "infinite_horizon_info_thm": "Theorem 5.5",
    "Bellman_eqn": "eq. (24)",
    "SN_remark": "Remark 5.6",
    "infinite_horizon_thm": "Theorem 5.7",
    "finite_horizon_problem_partial_CSI": "eq. (25)",
    "infinite_horizon_problem_partial_CSI": "eq. (26)",
    "remote_estimator_eqns_tx_meas": "eq. (27)",
    "finite_horizon_problem_full_CSI_tx_meas": "eq. (28)",
    "structural_thm_full_CSI_tx_meas": "Theorem 6.1",
    "finite_horizon_problem_partial_CSI_tx_meas": "eq. (29)",
    "fixed_Pi_e_thm_partial_CSI_tx_meas": "Theorem 6.3",
}


def cite(label: str) -> str:
    """``"<number> (<label>)"`` for a label of the paper (``KeyError`` for an unknown label)."""
    return f"{REFERENCES[label]} ({label})"
