"""Adjacent pairs: exact losses, an adversarial worst-pair search and an exact small MILP; their Gaussian versions.

The privacy loss of one adjacent pair (agent ``i`` sees ``y`` or ``y' = y + dy``, every
other broadcast equal) is ``sum_k ||beta(k)||_1 / b_i(k)`` where ``beta = xhat_y - xhat_y'``
is the difference of the agent's two estimates.  Every response is produced by the
protocol's own observer update (:mod:`dpdesign.model.protocol`), never by the accountant's
formulas, so a wrong model in the accountant shows up as a pair that beats it.

``checks`` holds the checks at the door; ``contraction`` the estimate difference's update
and the proofs that it contracts; ``responses`` the impulse responses with proven tails;
``losses`` the exact loss of given pairs; ``vertices`` the fast evaluation of vertex pairs;
``search`` the adversarial search; ``milp`` the exact worst pair on a short horizon;
``setup`` what both searches run on; ``gaussian`` the search of a Gaussian design (the pair
of largest sensitivity ``mu = sqrt(sum_k ||beta(k)||_2^2 / sigma_i(k)^2)``, a lower bound on
the worst) and its exact reference on short horizons (every vertex sequence enumerated:
maximising a convex quadratic is not an LP, so the MILP has no Gaussian counterpart); ``initial_state`` the
pairs of initial-state neighbouring (one agent's initial state moves by v with ``||v||_1 <= m``), whose exact
worst is one of the 2n vertices ``+-m e_j``.

References
----------
Zong et al., Definition of adjacent outputs, Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order).
"""

from dpdesign.analysis.pairs.checks import MAX_LAGS, MAX_PERIOD, check_agent, check_degrees, check_dy
from dpdesign.analysis.pairs.initial_state import InitialStatePairs, initial_state_pair_loss, initial_state_pairs
from dpdesign.analysis.pairs.gaussian import ExactGaussianPair, GaussianPairSearch, exact_gaussian_pair, search_gaussian_pair
from dpdesign.analysis.pairs.losses import pair_loss, pair_losses, pair_sensitivities, pair_sensitivity
from dpdesign.analysis.pairs.milp import ExactPair, exact_worst_pair
from dpdesign.analysis.pairs.responses import MAX_DY, NEGLECT, Response, dy_horizon, impulse_response
from dpdesign.analysis.pairs.search import PairSearch, agent_classes, search_worst_pair, worst_pair

__all__ = ["Response", "PairSearch", "ExactPair", "impulse_response", "pair_losses", "pair_loss", "worst_pair",
           "search_worst_pair", "exact_worst_pair", "agent_classes", "check_agent", "check_dy", "check_degrees", "dy_horizon",
           "NEGLECT", "MAX_LAGS", "MAX_DY", "MAX_PERIOD", "GaussianPairSearch", "ExactGaussianPair", "search_gaussian_pair",
           "exact_gaussian_pair", "pair_sensitivities", "pair_sensitivity", "InitialStatePairs", "initial_state_pairs",
           "initial_state_pair_loss"]
