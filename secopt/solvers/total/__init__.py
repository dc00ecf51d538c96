"""The expected total until a target (``until=``): policy and value iteration, the LP and CMDPs."""
