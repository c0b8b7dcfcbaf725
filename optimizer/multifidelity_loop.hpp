#pragma once
// The two-fidelity Bayesian loop: run_bayes_loop with a cheap fidelity (LoopProblem::cheap).
//  1. start: a seeded Latin hypercube of cheap points (2 max(2d + 1, 5)), and a maximin subset of
//     max(d + 1, 3) of them also run at the expensive fidelity (nested designs: the discrepancy GP
//     sees exact cheap runs at its points); all in one batch;
//  2. surrogates: per output the cheap fidelity measures, autoregressive co-kriging
//     (optimizer/cokriging.hpp: expensive = rho cheap + delta); per other output, a GP on the
//     expensive runs; all predict the expensive fidelity, on which the misfit and its EI are
//     computed; the incumbent is the expensive run of smallest surrogate misfit, so the optimum
//     reported is always confirmed by an expensive run;
//  3. per batch point: the EI maximiser u, then its fidelity by cost-weighted acquisition: a run at
//     fidelity l is worth EI(u) x share_l(u) / cost_l, where share_l is the share of the expensive
//     prediction's variance at u (in sigma units, summed over outputs) that a run at l removes:
//         cheap:     sum_i rho_i^2 v_ci^2 / (v_ci + n_ci)   (the cheap part, for measured outputs)
//         expensive: sum_i v_i^2 / (v_i + n_ei)             (all of it, up to the noise)
//     divided by sum_i v_i (v_ci cheap GP variance, v_i the expensive prediction's, n the floors).
//     This is the augmented EI of Huang, Allen, Notz & Miller (2006, Struct. Multidisc. Optim. 32)
//     with their correlation and noise factors replaced by the variance a run removes, which is
//     what several outputs with their own rho add up. A cheap run is chosen when its share per
//     cost beats the expensive one's: where the cheap surrogate is uncertain; once it is known at
//     u, only an expensive run can resolve the discrepancy there, and it is chosen;
//  4. stop as the single-fidelity loop (converged at an expensive incumbent, budget, stalled); the
//     budget is in expensive evaluations, a cheap one counting its relative cost; an iteration
//     of cheap runs alone neither improves nor stalls the search.
// The noise floors (one per fidelity) come from the observations' own variances (S-seed means) or
// the given floor: no noise sites are run.
#include "optimizer/bayes_loop.hpp"

namespace regocal::detail {

LoopResult run_two_fidelity_loop(const LoopProblem& problem, const LoopOptions& options);

}  // namespace regocal::detail
