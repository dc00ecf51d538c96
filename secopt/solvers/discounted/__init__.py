"""The discounted criterion: policy iteration, value iteration, the LP and CMDPs."""
