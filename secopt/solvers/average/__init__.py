"""The average-cost criterion: policy iteration, relative value iteration, the
occupation-measure LP with its crossover, and constrained designs (:mod:`.cmdp`)."""
